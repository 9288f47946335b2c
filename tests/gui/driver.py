"""Blender-side driver of the real-window tier: runs *inside* the Debian 13 Blender (``--python driver.py``).

It installs the add-on zip the way a user does (``extensions.package_install_files``), then steps a scenario
generator from ``bpy.app.timers`` so Blender's event loop keeps drawing between the steps: a step yields the
seconds to wait, or waits for redraws through :meth:`Driver.redraw` (a ``POST_PIXEL`` draw handler counts and
times every 3D view redraw).  Input goes through ``Window.event_simulate`` (Blender runs with
``--enable-event-simulate``, as its own UI tests do), screenshots through the X server (``import -window root``,
what is on the screen, not what Blender thinks it drew).  Everything the host-side test checks is written to
``$GUI_OUT/result.json``: the scenario's records, the screenshots' names with the window and region rectangles
they need, and any exception (then Blender still quits, and the test fails on it).

Environment: ``GUI_ZIP`` (the add-on), ``GUI_OUT`` (output folder), ``GUI_SCENARIO`` (a ``.py`` file defining
``scenario(d)``, a generator taking the :class:`Driver`).  Runs on the system Python of the Debian Blender.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import time
import traceback

import bpy

ADDON = "bl_ext.user_default.shadow_toolkit"
"""The installed add-on's module (repository ``user_default``, extension id ``shadow_toolkit``)."""


class ScenarioError(AssertionError):
    """A check inside the scenario failed (reported in result.json, the test fails on it)."""


class Driver:
    def __init__(self, out: str):
        self.out = out
        self.result: dict = {"records": {}, "shots": {}, "errors": [], "log": []}
        self.draws: dict[int, list[float]] = {}  # region pointer -> perf_counter of each POST_PIXEL draw
        self.handle = bpy.types.SpaceView3D.draw_handler_add(self._on_draw, (), "WINDOW", "POST_PIXEL")
        self.pending_read = None  # a callable run inside the next 3D view draw (GPU context current)

    # -- bookkeeping ---------------------------------------------------------------------------------
    def _on_draw(self) -> None:
        region = bpy.context.region
        if region is not None:
            self.draws.setdefault(region.as_pointer(), []).append(time.perf_counter())
        job = self.pending_read
        if job is not None and job[0] == (region.as_pointer() if region else None):
            self.pending_read = None
            try:
                job[2].append(job[1]())
            except Exception as exc:  # noqa: BLE001 - recorded, the scenario raises it
                job[2].append(exc)

    def record(self, key: str, value) -> None:
        self.result["records"][key] = value

    def log(self, text: str) -> None:
        self.result["log"].append(f"{time.monotonic():.2f} {text}")
        print(f"gui-driver: {text}", flush=True)

    def check(self, ok: bool, message: str) -> None:
        if not ok:
            raise ScenarioError(message)

    def write(self) -> None:
        path = os.path.join(self.out, "result.json")
        with open(path + ".partial", "w") as f:
            json.dump(self.result, f, indent=1, default=str)
        os.replace(path + ".partial", path)

    # -- the add-on ----------------------------------------------------------------------------------
    def install(self, zip_path: str) -> None:
        """Install and enable the zip as a user does (Get Extensions > Install from Disk)."""
        t = time.perf_counter()
        bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
        self.check(ADDON in sys.modules, f"{ADDON} is not imported after package_install_files")
        self.check(hasattr(bpy.types.Scene, "shadow_toolkit"), "Scene.shadow_toolkit is missing after install")
        self.record("install_s", time.perf_counter() - t)

    def module(self, name: str):
        """A module of the installed add-on, e.g. ``shadow_addon.blender.state`` (imported if it is not yet)."""
        import importlib

        return importlib.import_module(f"{ADDON}.{name}")

    @property
    def state(self):
        return self.module("shadow_addon.blender.state").STATE

    # -- the screen ----------------------------------------------------------------------------------
    @property
    def window(self):
        return bpy.context.window_manager.windows[0]

    def areas(self, kind: str = "VIEW_3D") -> list:
        return [a for a in self.window.screen.areas if a.type == kind]

    def area(self, kind: str = "VIEW_3D"):
        found = self.areas(kind)
        self.check(bool(found), f"no {kind} area on the screen")
        return max(found, key=lambda a: a.width * a.height)

    @staticmethod
    def region(area, kind: str = "WINDOW"):
        return next(r for r in area.regions if r.type == kind)

    def override(self, area=None, region_type: str = "WINDOW"):
        area = area or self.area()
        return bpy.context.temp_override(window=self.window, area=area, region=self.region(area, region_type))

    def rect(self, region) -> list[int]:
        """``[x, y, width, height]`` of a region in window pixels (y up from the window's bottom)."""
        return [region.x, region.y, region.width, region.height]

    def redraw(self, area=None, n: int = 1, timeout: float = 120.0):
        """Tag the view for redraw and wait (yielding to Blender) until its main region drew ``n`` more times."""
        area = area or self.area()
        key = self.region(area).as_pointer()
        start = len(self.draws.get(key, ()))
        t0 = time.monotonic()
        while len(self.draws.get(key, ())) < start + n:
            area.tag_redraw()
            self.check(time.monotonic() - t0 < timeout, f"the 3D view did not redraw within {timeout:.0f} s")
            yield 0.02

    def settle(self, area=None, timeout: float = 60.0):
        """Wait until the overlay's reduced navigation frame (if any) is refined and drawn at full size."""
        yield 0.4  # longer than the overlay's REFINE_DELAY
        t0 = time.monotonic()
        overlay = self.module("shadow_addon.blender.overlay")
        while any(overlay.needs_refine(k) for k in list(self.state.views)):
            self.check(time.monotonic() - t0 < timeout, "the overlay never refined its navigation frame")
            yield 0.1
        yield from self.redraw(area, 2)

    def read_in_draw(self, fn, area=None):
        """Run ``fn()`` inside the next draw of the view (GPU context current there); yields, returns its value."""
        area = area or self.area()
        box: list = []
        self.pending_read = (self.region(area).as_pointer(), fn, box)
        t0 = time.monotonic()
        while not box:
            area.tag_redraw()
            self.check(time.monotonic() - t0 < 60, "no draw ran the read")
            yield 0.02
        if isinstance(box[0], Exception):
            raise box[0]
        return box[0]

    def read_frame(self, area=None, what: str = "factor"):
        """The view's cached overlay frame as drawn (read inside its draw): the shadow factor (H, W) float or the
        picture's sRGB bytes (H, W, 4), row 0 at the top; yields."""
        area = area or self.area()
        key = self.region(area).as_pointer()

        def read():
            entry = self.state.views[key]
            self.check(entry.scale == 1.0, "the overlay's frame is still a reduced navigation frame")
            renderer = self.state.renderers[entry.renderer_key]
            tex = renderer.factor_texture if what == "factor" else renderer.color_texture
            data = self.module("shadow_addon.core.gpu_util").read_texture(tex)  # row 0 at the top
            if what == "factor":
                return data if data.ndim == 2 else data[..., 0].copy()
            return self.module("shadow_addon.render.renderer").to_srgb8(data)

        return (yield from self.read_in_draw(read, area))

    def save_frame(self, name: str, area=None, what: str = "factor", plain: bool = True, stable: bool = False):
        """Screenshot ``name`` and the overlay frame beside it (``name.npy``) with the view's rectangle; with
        ``plain`` first ``name_plain``, the same view with the overlay off; yields."""
        import numpy as np

        area = area or self.area()
        settings = bpy.context.scene.shadow_toolkit
        if plain:
            settings.overlay = False
            yield from self.redraw(area, 2)
            if stable:
                yield from self.stable(area, name=f"{name}_plain")
            self.shot(f"{name}_plain", view=self.rect(self.region(area)))
            settings.overlay = True
        yield from self.settle(area)
        if stable:
            yield from self.stable(area, name=name)
        self.shot(name, view=self.rect(self.region(area)))
        frame = yield from self.read_frame(area, what)
        np.save(os.path.join(self.out, f"{name}.npy"), frame)
        return frame

    def stable(self, area=None, timeout: float = 240.0, name: str = "frame"):
        """Wait until two screenshots a redraw apart are equal (Material Preview compiles shaders first)."""
        import numpy as np

        t0, last = time.monotonic(), None
        while True:
            yield from self.redraw(area, 1)
            yield 0.5
            img = self.grab()
            if last is not None and np.array_equal(img, last):
                return
            self.check(time.monotonic() - t0 < timeout, f"{name}: the view kept changing for {timeout:.0f} s")
            last = img

    def shot(self, name: str, **meta) -> str:
        """A screenshot of the whole X screen (PNG under OUT), with the window and 3D view rectangles it needs."""
        path = os.path.join(self.out, f"{name}.png")
        subprocess.run(["import", "-window", "root", path], check=True, timeout=60)
        w = self.window
        meta.update(
            window=[w.x, w.y, w.width, w.height],
            views=[self.rect(self.region(a)) for a in self.areas()],
            sidebar=[self.rect(self.region(a, "UI")) for a in self.areas()],
        )
        self.result["shots"][name] = meta
        return path

    def grab(self):
        """The X screen now, as uint8 (H, W, 3) with row 0 at the top (for finding widgets inside the scenario)."""
        import numpy as np

        path = os.path.join(self.out, "grab.rgb")
        subprocess.run(["import", "-window", "root", "-depth", "8", f"rgb:{path}"], check=True, timeout=60)
        data = np.fromfile(path, np.uint8)
        os.remove(path)
        width, height = (int(v) for v in os.environ["GUI_SCREEN"].split("x"))
        return data.reshape(height, width, 3)

    def screen_row(self, y: int) -> int:
        """The screenshot row of window height ``y`` (windows sit at the screen's top-left, no window manager)."""
        return self.window.y + self.window.height - 1 - int(y)

    def bands(self, img, region, color, frac: float = 0.25, x0: float = 0.03, x1: float = 0.9) -> list[tuple]:
        """Widget rows of ``color`` (RGB, Blender's default theme) in ``region`` of the screenshot ``img``.

        A row belongs to a band when more than ``frac`` of the pixels between ``x0`` and ``x1`` of the region's
        width have exactly that colour; returns ``(top_y, bottom_y, centre_y)`` in window coordinates (y up),
        from the top of the region down.  Blender exposes no widget coordinates to Python, so the sidebar's
        buttons are found on the screen as a user sees them, and every click is checked by its effect.
        """
        import numpy as np

        top, bottom = self.screen_row(region.y + region.height - 1), self.screen_row(region.y)
        left, right = region.x + int(x0 * region.width), region.x + int(x1 * region.width)
        crop = img[top : bottom + 1, left:right].astype(np.int16)
        hit = (np.abs(crop - np.array(color, np.int16)).max(axis=2) <= 2).mean(axis=1) > frac
        out, start = [], None
        for i, h in enumerate(list(hit) + [False]):
            if h and start is None:
                start = i
            elif not h and start is not None:
                if i - start >= 8:  # a widget is about 20 pixels high; thinner runs are text or lines
                    y_top, y_bottom = self.screen_row(top + start), self.screen_row(top + i - 1)
                    out.append((y_top, y_bottom, (y_top + y_bottom) // 2))
                start = None
        return out

    # -- input (Window.event_simulate: coordinates in window pixels, y up) -----------------------------
    mouse = (0, 0)
    """Where the simulated pointer is: every simulated event carries a position, keys included."""

    def move(self, x: int, y: int) -> None:
        self.mouse = (int(x), int(y))
        self.window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=int(x), y=int(y))

    def click(self, x: int, y: int, button: str = "LEFTMOUSE"):
        self.move(x, y)
        yield 0.05
        self.window.event_simulate(type=button, value="PRESS", x=int(x), y=int(y))
        yield 0.05
        self.window.event_simulate(type=button, value="RELEASE", x=int(x), y=int(y))
        yield 0.1

    def key(self, key: str, x: int | None = None, y: int | None = None, **mods):
        if x is not None:
            self.move(x, y)
            yield 0.05
        x, y = self.mouse
        self.window.event_simulate(type=key, value="PRESS", x=x, y=y, **mods)
        yield 0.05
        self.window.event_simulate(type=key, value="RELEASE", x=x, y=y, **mods)
        yield 0.1

    def drag(self, x0: int, y0: int, x1: int, y1: int, steps: int = 8, button: str = "MIDDLEMOUSE", area=None):
        """Press ``button`` at (x0, y0), move to (x1, y1) in ``steps`` (one redraw each), release."""
        self.move(x0, y0)
        yield 0.05
        self.window.event_simulate(type=button, value="PRESS", x=int(x0), y=int(y0))
        yield 0.05
        for i in range(1, steps + 1):
            x = x0 + (x1 - x0) * i / steps
            y = y0 + (y1 - y0) * i / steps
            self.window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=int(x), y=int(y))
            yield from self.redraw(area, 1)
        self.window.event_simulate(type=button, value="RELEASE", x=int(x1), y=int(y1))
        yield 0.1

    def xdotool(self, *args: str) -> str:
        return subprocess.run(["xdotool", *args], check=True, capture_output=True, text=True, timeout=30).stdout


def _load_scenario(path: str):
    spec = importlib.util.spec_from_file_location("gui_scenario", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.scenario


def main() -> None:
    out = os.environ["GUI_OUT"]
    d = Driver(out)
    try:
        bpy.context.preferences.view.show_splash = False
        d.install(os.environ["GUI_ZIP"])
        gen = _load_scenario(os.environ["GUI_SCENARIO"])(d)
    except Exception:  # noqa: BLE001 - reported to the test
        d.result["errors"].append(traceback.format_exc())
        d.write()
        raise
    d.write()

    def finish(quit_blender: bool = True) -> None:
        d.result["finished"] = time.monotonic()
        d.write()
        if quit_blender:
            bpy.ops.wm.quit_blender()

    def step():
        try:
            delay = next(gen)
        except StopIteration:
            finish(d.result.get("quit", True))
            return None
        except Exception:  # noqa: BLE001 - reported to the test, Blender still quits
            d.result["errors"].append(traceback.format_exc())
            print(d.result["errors"][-1], file=sys.stderr, flush=True)
            finish()
            return None
        return max(0.0, float(delay or 0.0))

    bpy.app.timers.register(step, first_interval=1.0, persistent=True)


main()
