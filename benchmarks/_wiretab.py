"""A studio tab without a page: a websocket client speaking viser's protocol (token in the URL).

It connects like a browser tab (viser counts it once it reports its camera), so the studio makes
it a view of its own; :meth:`WireTab.drag` drags that view's gizmo at the fastest rate viser's page
sends poses, recording when each pose left and when each mesh update (a message at least as large
as the vertex positions) arrived.  Shared by ``bench_studio.py`` and ``bench_studio_tabs.py``.
"""

from __future__ import annotations

import threading
import time

import numpy as np

#: viser's page sends a gizmo pose at most every 50 ms while dragging (its client-side throttle)
CLIENT_THROTTLE_S = 0.050


class WireTab:
    """``with WireTab(studio, n_vertices) as tab:`` — one more tab of ``studio``; ``tab.view`` is its view."""

    def __init__(self, studio, n_vertices: int):
        self.studio = studio
        self.mesh_bytes = 12 * n_vertices
        self.recv: list[float] = []
        self._done = threading.Event()

    def __enter__(self) -> WireTab:
        import msgspec
        import viser
        from websockets.sync.client import connect

        st = self.studio
        self.enc = msgspec.msgpack.encode
        before = set(st.server.get_clients())
        self.ws = connect(f"ws://127.0.0.1:{st.port}/?token={st.token}", max_size=None, proxy=None,
                          subprotocols=[f"viser-v{viser.__version__}"], open_timeout=60)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        cam = st.server.initial_camera
        self.ws.send(self.enc({"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0],
                               "position": [float(x) for x in cam.position], "fov": 1.0, "near": 0.01,
                               "far": 1000.0, "image_height": 800, "image_width": 1280,
                               "look_at": [float(x) for x in cam.look_at], "up_direction": [float(x) for x in cam.up]}))
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end:
            new = set(st.server.get_clients()) - before
            if new and next(iter(new)) in st.views:
                break
            time.sleep(0.02)
        else:
            raise RuntimeError("the wire tab did not get a view")
        self.client_id = next(iter(new))
        self.view = st.views[self.client_id]
        return self

    def _read(self) -> None:
        while not self._done.is_set():
            try:
                m = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # noqa: BLE001 -- closed at the end
                return
            if isinstance(m, bytes) and len(m) >= self.mesh_bytes:
                self.recv.append(time.perf_counter())

    def look_at(self, name: str | None, frame: int) -> None:
        """Select handle ``name`` and go to ``frame`` in this tab (its own view)."""
        self.view.post("select", name=name)
        self.view.post("frame", key="frame", frame=frame)
        assert self.studio.wait_idle(300)

    def drag(self, seconds: float, lift: float) -> dict:
        """Drag this tab's gizmo up by ``lift`` over ``seconds``, a pose every CLIENT_THROTTLE_S."""
        g = self.view.gizmo
        p0 = np.asarray(g.position, float)
        wxyz = [float(x) for x in g.wxyz]
        owner = str(self.client_id)  # the gizmo is this client's scene node
        time.sleep(1.0)  # whatever the setup sent has arrived
        self.recv.clear()
        sent, heights = [], []
        self.ws.send(self.enc({"type": "TransformControlsDragStartMessage", "name": "/gizmo", "owner": owner}))
        t_end = time.perf_counter() + seconds
        k = 0
        while time.perf_counter() < t_end:
            k += 1
            off = lift * k * CLIENT_THROTTLE_S / seconds  # rising: every pose has its own height
            self.ws.send(self.enc({"type": "TransformControlsUpdateMessage", "name": "/gizmo", "wxyz": wxyz,
                                   "position": [float(p0[0]), float(p0[1] + off), float(p0[2])], "owner": owner}))
            sent.append(time.perf_counter())
            heights.append(float(p0[1] + off))
            time.sleep(CLIENT_THROTTLE_S)
        self.ws.send(self.enc({"type": "TransformControlsDragEndMessage", "name": "/gizmo", "owner": owner}))
        self.studio.wait_idle(300)
        time.sleep(0.5)
        rec = np.asarray(self.recv)
        rts = [float(rec[i] - x) for x in sent if (i := np.searchsorted(rec, x)) < rec.size]
        during = rec[(rec >= sent[0]) & (rec <= sent[-1])] if sent else rec
        ups = float(during.size / (sent[-1] - sent[0])) if len(sent) > 1 else 0.0
        return {"rts": rts, "ups": ups, "events": len(sent), "updates": int(rec.size), "sent": sent,
                "heights": heights}

    def __exit__(self, *exc) -> None:
        self._done.set()
        self.ws.close()
        self._reader.join(2)
        cid = self.client_id if hasattr(self, "client_id") else None
        t_end = time.monotonic() + 60
        while cid is not None and cid in self.studio.views and time.monotonic() < t_end:
            time.sleep(0.02)
