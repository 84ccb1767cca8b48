"""The replay page: one self-contained HTML file (:func:`render_page`).

The page holds MeshCat's viewer script (three.js with dat.GUI, ``main.min.js`` of the
``meshcat`` package, about 0.8 MB) inline, the drawing commands as base64 msgpack lines that
it decodes and runs in order at load time, a legend, and a readout of the time, the object's
predicted (and replayed) angle and what it does (the heading folds the legend away).
Nothing is fetched: no URL is loaded, every
byte the page needs is in the file.

Controls: MeshCat's panel (top right) has *Animations → default*: play, pause, reset, a time
slider and the time scale (1 = real time; 0.1 for slow motion), and a visibility box per
scene element; the mouse turns (left), pans (right) and zooms (wheel). The address may end
with ``#t=1.25`` to open paused at that time (s).

For scripts and tests the page exposes ``window.jaxpivotReplay``: ``ready`` (true once every
command ran), ``duration`` (s), ``seek(t)`` (moves the time slider, whose step is 1 ms),
``play()``, ``pause()``, ``time()``; and ``window.viewer``, MeshCat's viewer (its
``handle_command`` takes the commands of :mod:`jaxpivot.viewer._commands` as objects).
"""

from __future__ import annotations

import base64
import html
import json
import math

import numpy as np

from jaxpivot.viewer._commands import pack
from jaxpivot.viewer.timeline import Phase

_PHASES = {int(Phase.CARRIED): "carried in the grip", int(Phase.SWINGING): "swinging",
           int(Phase.AT_REST): "at rest"}  # fmt: skip


def viewer_script() -> tuple[str, str]:
    """(MeshCat's ``main.min.js``, its licence notices), read from the installed package."""
    from jaxpivot.viewer._commands import viewer_assets

    dist = viewer_assets() / "dist"
    notices = dist / "main.min.js.LICENSE.txt"
    return ((dist / "main.min.js").read_text(encoding="utf-8"),
            notices.read_text(encoding="utf-8") if notices.is_file() else "")  # fmt: skip


def readout_data(tl) -> dict:
    """What the page's readout shows per key time: t (s), θ (deg), the phase text, and the
    replayed θ (deg, null where none)."""
    rep = [None if not np.isfinite(x) else round(math.degrees(x), 3) for x in tl.replay_theta]
    return {"t": [round(float(x), 6) for x in tl.t],
            "theta": [round(math.degrees(float(x)), 3) for x in tl.theta],
            "phase": [_PHASES[int(p)] for p in tl.phase], "replay": rep}  # fmt: skip


def _legend(items) -> str:
    rows = "".join(f'<div><span class="sw" style="background:#{c:06x}"></span>{html.escape(t)}'
                   f"</div>" for t, c in items)  # fmt: skip
    return f'<div id="jp-legend">{rows}</div>'


_STYLE = """
body { margin: 0; font: 13px/1.35 system-ui, sans-serif; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#jp-info { position: absolute; left: 8px; bottom: 8px; max-width: 40em; padding: 6px 9px;
  font-size: 12px; background: rgba(255,255,255,0.82); border-radius: 6px;
  pointer-events: none; }
#jp-info summary { font-size: 14px; font-weight: bold; margin: 0 0 3px 0; cursor: pointer;
  pointer-events: auto; }
#jp-readout { font-family: ui-monospace, monospace; margin: 4px 0; white-space: pre; }
#jp-legend .sw { display: inline-block; width: 11px; height: 11px; margin-right: 6px;
  border-radius: 2px; vertical-align: -1px; }
#jp-notes { color: #7a4b00; margin-top: 4px; }
"""

_SCRIPT = """
(function () {
  const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  window.viewer = viewer;
  const lines = document.getElementById("jp-commands").textContent.split("\\n");
  for (const line of lines) {
    if (!line) continue;
    const bin = atob(line);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }
  viewer.scene.traverse(function (o) {
    if (o.isMesh && o.geometry && !o.geometry.getAttribute("normal")) {
      o.geometry.computeVertexNormals();
    }
  });
  viewer.gui.open();  // the panel open, its long scene tree folded, the animation's controls shown
  const folders = viewer.gui.__folders || {};
  if (folders.Scene) folders.Scene.close();
  const setup = JSON.parse(document.getElementById("jp-setup").textContent);
  const zup = (p) => [p[0], p[2], -p[1]];  // base frame (z up) -> the camera's frame (y up)
  viewer.camera.fov = setup.fov;
  viewer.camera.position.set(...zup(setup.camera));
  viewer.camera.updateProjectionMatrix();
  viewer.controls.target.set(...zup(setup.target));
  viewer.controls.update();
  const data = setup.readout;
  const out = document.getElementById("jp-readout");
  const anim = viewer.animator;
  function at(t) {
    let lo = 0, hi = data.t.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (data.t[mid] <= t) lo = mid; else hi = mid - 1;
    }
    return lo;
  }
  function show() {
    const t = anim.time || 0, i = at(t);
    let text = "t = " + t.toFixed(3) + " s   theta = " + data.theta[i].toFixed(2) +
      " deg (" + data.phase[i] + ")";
    if (data.replay[i] !== null) {
      text += "\\nMuJoCo replay: theta = " + data.replay[i].toFixed(2) + " deg";
    }
    if (out.textContent !== text) out.textContent = text;
    requestAnimationFrame(show);
  }
  show();
  window.jaxpivotReplay = {
    duration: anim.duration,
    seek: function (t) { anim.time_scrubber.setValue(t); viewer.set_dirty(); },
    play: function () { anim.play(); },
    pause: function () { anim.pause(); },
    time: function () { return anim.time; },
    ready: true,
  };
  const m = /[#&]t=([0-9.eE+-]+)/.exec(location.hash);
  if (m) { anim.pause(); window.jaxpivotReplay.seek(parseFloat(m[1])); }
})();
"""


def render_page(commands, *, title: str, lines, legend, notes, camera, target, readout,
                fov_deg: float = 40.0) -> str:  # fmt: skip
    """The HTML page.

    Args:
        commands: MeshCat command dicts, in order (see :mod:`jaxpivot.viewer._commands`).
        title: the heading; lines: the sentences under it.
        legend: ``(text, 0xRRGGBB)`` pairs. notes: sentences on what was assumed.
        camera, target: camera position and the point it looks at, (3,) m, base frame.
        readout: :func:`readout_data` of the timeline.
    """
    script, notices = viewer_script()
    blob = "\n".join(base64.b64encode(pack(c)).decode("ascii") for c in commands)
    setup = json.dumps({"camera": [float(x) for x in camera], "fov": float(fov_deg),
                        "target": [float(x) for x in target], "readout": readout})  # fmt: skip
    head = "".join(f"<div>{html.escape(s)}</div>" for s in lines)
    note = "".join(f'<div id="jp-notes">note: {html.escape(s)}</div>' for s in notes)
    comment = notices.replace("*/", "* /")
    return f"""<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{html.escape(title)}</title>
<style>{_STYLE}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="jp-info"><details open><summary>{html.escape(title)}</summary>{head}
{_legend(legend)}{note}</details><div id="jp-readout"></div></div>
<script>
/* MeshCat viewer (meshcat-python's main.min.js); bundled notices:
{comment}
*/
{script}
</script>
<script id="jp-setup" type="application/json">{_safe_json(setup)}</script>
<script id="jp-commands" type="application/octet-stream">
{blob}
</script>
<script>{_SCRIPT}</script>
</body>
</html>
"""


def _safe_json(text: str) -> str:
    """JSON that cannot close its script element."""
    return text.replace("</", "<\\/")
