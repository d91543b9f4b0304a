"""The scene agrees with itself, frame by frame, in a real headless Chromium: running as fast as
possible (live, compare mode, a replay), each drawn frame's arrows start at their robots, the
trail ends at the box, the box stands where the server had it at the step the floor's caption
names, and the caption names the round and step of the status line.

What a frame draws is read in the page as it is drawn: the console's renderer (caught through
three.js's devtools hook) records, after each render of the scene, the nodes' world matrices
(viser's ``__viserMutable.nodeRefFromName``) and the node properties React has committed (the
fiber roots, caught through React's devtools hook) - not viser's store, which runs a frame
ahead of what is drawn. Every wait is on state, with a deadline."""

from __future__ import annotations

import math
import re


from pushlab.app.console import commands as cmd
from pushlab.app.console.compare import PairedRunner
from pushlab.app.console.scene import SCALE
from pushlab.app.console.server import Console
from tests.app.console.test_console_browser import (  # noqa: F401 - browser and contexts are fixtures
    DEADLINE, browser, contexts, make_console, pytestmark, replay_console, wait_for,
)

__all__ = ["browser", "contexts", "pytestmark"]

SIZE = {"width": 1280, "height": 800}
FRAMES = 6  # drawn frames checked per test, while the lab runs
TOLERANCE = 1e-3  # scene units (0.1 world units): the same point, drawn through float32

HOOKS = """(() => {
  const pl = (window.__pushlab = { renderers: [], roots: new Set(), frames: [] });
  const three = new EventTarget();
  three.addEventListener("observe", (e) => { if (e.detail && e.detail.isWebGLRenderer) pl.renderers.push(e.detail); });
  window.__THREE_DEVTOOLS__ = three;
  window.__REACT_DEVTOOLS_GLOBAL_HOOK__ = {
    supportsFiber: true, renderers: new Map(),
    inject(renderer) { const id = this.renderers.size + 1; this.renderers.set(id, renderer); return id; },
    onCommitFiberRoot(id, root) { pl.roots.add(root); },
    onCommitFiberUnmount() {}, onPostCommitFiberRoot() {}, checkDCE() {},
  };
})();"""

# Records, after each render of the scene into the page, what that frame drew (at most `keep` frames).
RECORD = """([labs, robots, keep]) => {
  const pl = window.__pushlab, mutable = window.__viserMutable;
  if (!mutable || pl.renderers.length === 0) return false;
  if (pl.armed) return true;
  const f32 = (a) => (a instanceof Float32Array ? a : a instanceof Uint8Array ? new Float32Array(a.slice().buffer) : Float32Array.from(a));
  const committed = () => {
    const out = {};
    for (const root of pl.roots) {
      if (root.containerInfo instanceof Node) continue;  // the page's own React root, not the scene's
      const stack = [root.current];
      while (stack.length) {
        const f = stack.pop();
        const p = f.memoizedProps;
        if (p && typeof p.name === "string" && p.props && typeof p.type === "string" && !(p.name in out)) out[p.name] = p.props;
        if (f.sibling) stack.push(f.sibling);
        if (f.child) stack.push(f.child);
      }
    }
    return out;
  };
  const inLab = (lab, name, local) => {  // a node's local point, in its lab's frame (scene units)
    const node = mutable.nodeRefFromName[name], frame = mutable.nodeRefFromName[lab];
    if (!node || !frame) return null;
    const p = node.localToWorld(new node.position.constructor(local[0], local[1], local[2]));
    frame.worldToLocal(p);
    return [p.x, p.y];
  };
  const status = () => {
    const found = Array.from(document.querySelectorAll("p")).map((e) => e.textContent).filter((t) => /round \\d+, step \\d+, reward/.test(t));
    return found.length ? found[0] : null;
  };
  const record = () => {
    const props = committed();
    const frame = { status: status(), labs: {} };
    for (const lab of labs) {
      const w = lab + "/world";
      const centre = (name) => {
        const q = props[name];
        return q && q.batched_positions ? inLab(w, name, Array.from(f32(q.batched_positions).slice(0, 3))) : inLab(w, name, [0, 0, 0]);
      };
      const last = (name) => { const q = props[name]; if (!q) return null; const p = f32(q.points); return inLab(w, name, Array.from(p.slice(p.length - 3))); };
      const entry = { box: centre(w + "/box"), trailEnd: last(w + "/trail/head"), label: props[w + "/label"] ? props[w + "/label"].text : null, robots: {} };
      for (const r of robots) {
        const q = props[w + "/forces/" + r];
        entry.robots[r] = {
          at: centre(w + "/robots/" + r),
          arrow: q ? inLab(w, w + "/forces/" + r, Array.from(f32(q.points).slice(0, 3))) : null,
          arrowShown: q ? q.scale !== 0 : false,
        };
      }
      frame.labs[lab] = entry;
    }
    pl.frames.push(frame);
    if (pl.frames.length > keep) pl.frames.shift();
  };
  for (const renderer of pl.renderers) {
    const render = renderer.render.bind(renderer);
    renderer.render = (scene, camera) => {
      render(scene, camera);
      if (scene.isScene && renderer.getRenderTarget() === null && renderer.domElement.width > 400) record();
    };
  }
  pl.armed = true;
  return true;
}"""


def watch(browser, contexts, console: Console):
    """A page on the console at 1280 x 800 whose frames are recorded as they are drawn."""
    context = browser.new_context(viewport=SIZE)
    contexts.append(context)
    context.set_default_timeout(DEADLINE * 1000)
    page = context.new_page()
    page.add_init_script(HOOKS)
    page.goto(console.url)
    labs = [scene.root for scene in console.scenes]
    robots = [r.name for r in console.runner.snapshot().robots]
    wait_for(lambda: page.evaluate(RECORD, [labs, robots, 400]), "the page's renderer and scene, hooked")
    return page


def log_steps(console: Console) -> dict[tuple[str, int, int], list]:
    """Where the server put each lab's box at each (round, step) it drew, in scene units."""
    steps: dict[tuple[str, int, int], list] = {}
    for scene in console.scenes:
        draw = scene.update

        def logged(snap, *args, _draw=draw, _root=scene.root, **kwargs):
            steps.setdefault((_root, snap.round, snap.step), []).append((snap.box[0] * SCALE, snap.box[1] * SCALE))
            _draw(snap, *args, **kwargs)

        scene.update = logged
    return steps


def round_and_step(text: str, pattern: str) -> tuple[int, int]:
    found = re.search(pattern, text)
    assert found, f"no round and step in {text!r}"
    return int(found[1]), int(found[2])


def check_frames(page, console: Console, steps: dict, *, since: int = 0) -> int:
    """Check every frame drawn while the lab ran (at least FRAMES of them); the frames checked."""

    def running_frames():
        frames = page.evaluate("window.__pushlab.frames")
        return [f for f in frames if f["status"] and all(lab["label"] and lab["box"] and lab["trailEnd"] for lab in f["labs"].values())
                and round_and_step(f["status"], r"round (\d+), step (\d+), reward") > (0, since)]  # fmt: skip

    frames = wait_for(lambda: (lambda fs: fs if len(fs) >= FRAMES else None)(running_frames()), f"{FRAMES} frames drawn while running", timeout=4 * DEADLINE)
    moved = set()
    for frame in frames:
        status = frame["status"]
        for root, lab in frame["labs"].items():
            caption = round_and_step(lab["label"], r"round (\d+) · step (\d+)")
            said = round_and_step(status, r"round (\d+), step (\d+), reward" if not root else r"beside it: round (\d+), step (\d+)")
            assert caption == said, f"{root or 'the lab'}: the caption says {lab['label']!r}, the status line {status!r}"
            box = lab["box"]
            assert any(math.dist(box, at) < TOLERANCE for at in steps[(root, *caption)]), f"{root}: the box drawn at {box}, not where step {caption} had it: {steps[(root, *caption)]}"
            assert math.dist(lab["trailEnd"], box) < TOLERANCE, f"{root}: the trail ends at {lab['trailEnd']}, the box is at {box}"
            for name, robot in lab["robots"].items():
                if robot["arrowShown"]:
                    assert math.dist(robot["arrow"], robot["at"]) < TOLERANCE, f"{root}: {name}'s arrow starts at {robot['arrow']}, the robot is at {robot['at']}"
            moved.add((root, caption))
    assert len(moved) >= 3, f"the frames checked show too few steps: {sorted(moved)}"  # they were drawn while it ran
    return len(frames)


def run_fast(console: Console) -> None:
    console.runner.submit(cmd.SetSpeed(None, None))
    console.runner.submit(cmd.Run(None))


def test_each_frame_shows_one_step_live_as_fast_as_possible(browser, contexts, tmp_path):
    console = make_console(tmp_path)
    try:
        steps = log_steps(console)
        page = watch(browser, contexts, console)
        run_fast(console)
        check_frames(page, console, steps)
        page.screenshot(path=str(tmp_path / "live.png"))
    finally:
        console.stop()


def test_each_frame_shows_one_step_on_both_floors_of_compare_mode(browser, contexts, tmp_path):
    console = make_console(tmp_path, runner_class=PairedRunner)
    try:
        steps = log_steps(console)
        page = watch(browser, contexts, console)
        run_fast(console)
        check_frames(page, console, steps)
    finally:
        console.stop()


def test_each_frame_shows_one_step_of_a_replay_played_at_500_steps_a_second(browser, contexts, tmp_path):
    console = replay_console(tmp_path)
    try:
        steps = log_steps(console)
        page = watch(browser, contexts, console)
        console.runner.submit(cmd.SetSpeed(None, 500.0))
        console.runner.submit(cmd.Run(None))
        assert len(console.runner.recording.arrays["box"]) > 100 * FRAMES / 10  # long enough to be playing while the frames are drawn
        check_frames(page, console, steps)
    finally:
        console.stop()
