"""The Meshcat server that :class:`~rabbit_pin.viewer.Viewer` runs in a child process.

meshcat's own ZMQ/websocket bridge, but with the HTTP server and the ZeroMQ socket bound to the
given host only (the stock ``meshcat-server`` listens on every interface), ports chosen by the
OS when 0, and an exit when the parent process is gone. Run as::

    python -m rabbit_pin.viewer.meshcat_server HOST WEB_PORT ZMQ_PORT PARENT_PID

It prints ``zmq_url=...`` and ``web_url=...`` once it listens.
"""

import os
import sys
import warnings

import tornado.httpserver
import tornado.ioloop
import tornado.netutil
import zmq
from meshcat.servers.tree import SceneTree
from meshcat.servers.zmqserver import ZMQWebSocketBridge


class LocalBridge(ZMQWebSocketBridge):
    """meshcat's bridge, listening on ``host`` only."""

    def __init__(self, host: str, port: int, zmq_port: int) -> None:
        self.host = host
        self.websocket_pool = set()
        self.app = self.make_app()
        self.ioloop = tornado.ioloop.IOLoop.current()
        zmq_url = f"tcp://{host}:{zmq_port if zmq_port else '*'}"
        self.zmq_socket, self.zmq_stream, _ = self.setup_zmq(zmq_url)
        self.zmq_url = self.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
        sockets = tornado.netutil.bind_sockets(port, address=host)
        tornado.httpserver.HTTPServer(self.app).add_sockets(sockets)
        self.fileserver_port = sockets[0].getsockname()[1]
        self.web_url = f"http://{host}:{self.fileserver_port}/static/"
        self.tree = SceneTree()


def main(argv: list[str]) -> int:
    warnings.simplefilter("ignore")
    host, port, zmq_port, parent = argv[0], int(argv[1]), int(argv[2]), int(argv[3])
    try:
        bridge = LocalBridge(host, port, zmq_port)
    except Exception as exc:  # e.g. the port is in use: one line for the parent's error message
        sys.stderr.write(f"cannot listen on {host}: {type(exc).__name__}: {exc}\n")
        return 1

    def watch_parent() -> None:
        if os.getppid() != parent:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(watch_parent, 1000).start()
    print("zmq_url=" + bridge.zmq_url)
    print("web_url=" + bridge.web_url, flush=True)
    bridge.run()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
