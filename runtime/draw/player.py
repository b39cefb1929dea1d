"""The HTML player: an animation as a self-contained page (or a fragment for a notebook).

This module owns the player: the frames as base64 PNG images (quantized to one palette by the
GIF writer's :class:`~mechc.runtime.draw.gif.Quantizer`), the time of each frame, and a small
script and stylesheet for play/pause, a scrubber and single steps, looping for ever or a
number of plays. `render_html` makes the text (a whole page, or the fragment that
``MechcAnimation`` shows in a notebook) and `write_html` writes the page through
``atomic_write``. Text put into the page is escaped with :func:`html.escape`.
"""

from __future__ import annotations

import base64
import io
import json
import uuid
from contextlib import closing
from html import escape
from pathlib import Path

from ..files import atomic_write
from .figure import Scene
from .gif import Quantizer
from .scene import Indices, Progress

__all__ = ["PLAYER_CSS", "PLAYER_JS", "player_html", "render_html", "write_html"]


PLAYER_CSS = """\
.mechc-anim{font-family:system-ui,sans-serif;display:inline-block}
.mechc-anim img{display:block;border:1px solid #ddd}
.mechc-anim .mechc-controls{display:flex;align-items:center;gap:6px;margin-top:6px}
.mechc-anim button{min-width:2.4em}
.mechc-anim input[type=range]{flex:1}
.mechc-anim .mechc-time{font-family:monospace;min-width:10ch}
"""

PLAYER_JS = """\
(function(){
var id=%(id)s, frames=%(frames)s, times=%(times)s, fps=%(fps)s, loop=%(loop)s;
var root=document.getElementById(id), img=root.querySelector('img');
var play=root.querySelector('.mechc-play'), scrub=root.querySelector('.mechc-scrub');
var clock=root.querySelector('.mechc-time'), timer=null, k=0, plays=0;
function show(i){k=i;img.src='data:image/png;base64,'+frames[i];scrub.value=i;
  clock.textContent='t = '+times[i];}
function stop(){if(timer){clearInterval(timer);timer=null;}play.textContent='\\u25B6';
  play.title='play';}
function tick(){if(k+1<frames.length){show(k+1);return;}
  plays+=1; if(loop===0||plays<loop){show(0);}else{stop();}}
function start(){if(timer)return; if(k+1>=frames.length){show(0);plays=0;}
  timer=setInterval(tick,1000/fps);play.textContent='\\u23F8';play.title='pause';}
play.onclick=function(){if(timer){stop();}else{start();}};
scrub.oninput=function(){stop();show(parseInt(scrub.value,10));};
root.querySelector('.mechc-prev').onclick=function(){stop();
  show((k+frames.length-1)%%frames.length);};
root.querySelector('.mechc-next').onclick=function(){stop();show((k+1)%%frames.length);};
show(0); start();
})();
"""


def player_html(pngs: list[bytes], times: list[str], fps: float, loop: int,
                size: tuple[int, int], title: str, page: bool) -> str:
    """A self-contained player: the frames as base64 PNG images, play/pause, a scrubber."""
    ident = "mechc-" + uuid.uuid4().hex[:12]
    frames = [base64.b64encode(p).decode("ascii") for p in pngs]
    W, H = size
    body = (f'<div class="mechc-anim" id="{ident}">\n'
            f'<img width="{W}" height="{H}" alt="{escape(title)}" '
            f'src="data:image/png;base64,{frames[0]}">\n'
            '<div class="mechc-controls">'
            '<button class="mechc-prev" title="previous frame">&#x23EE;</button>'
            '<button class="mechc-play" title="play">&#x25B6;</button>'
            '<button class="mechc-next" title="next frame">&#x23ED;</button>'
            f'<input class="mechc-scrub" type="range" min="0" max="{len(frames) - 1}" '
            'value="0" step="1" aria-label="frame">'
            f'<span class="mechc-time">t = {escape(times[0])}</span></div>\n'
            f'<style>{PLAYER_CSS}</style>\n'
            '<script>\n' + PLAYER_JS % {"id": json.dumps(ident), "frames": json.dumps(frames),
                                        "times": json.dumps(times), "fps": f"{fps:g}",
                                        "loop": int(loop)} + '</script>\n</div>\n')
    if not page:
        return body
    return ('<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f'<title>{escape(title)}</title>\n</head>\n<body>\n{body}</body>\n</html>\n')


def render_html(scene: Scene, indices: Indices, fps: float, loop: int,
                progress: Progress | None, page: bool = True) -> str:
    """The player of ``scene`` at ``indices``: a whole page, or (``page=False``) the fragment
    a notebook shows."""
    probe = sorted({0, len(indices) // 2, len(indices) - 1})
    with closing(scene.frames([indices[k] for k in probe])) as sample:
        quantize = Quantizer([f.copy() for f in sample])
    pngs = []
    report = (lambda f: progress(0.95 * f)) if progress else None
    with closing(scene.frames(indices, report)) as frames:  # (closed here, not by the GC)
        for rgba in frames:
            im = quantize(rgba)
            buf = io.BytesIO()
            im.save(buf, format="PNG", compress_level=6)
            pngs.append(buf.getvalue())
    d = scene._decimals
    times = [f"{scene.times[s]:.{d}f} s" for s in indices]
    title = (scene.result.metadata or {}).get("mechanism") or "mechanism"
    return player_html(pngs, times, fps, loop, scene.size, f"{title} (mechc)", page)


def write_html(scene: Scene, indices: Indices, path: Path, fps: float, loop: int,
               progress: Progress | None) -> None:
    """Write the player as a page (atomically)."""
    text = render_html(scene, indices, fps, loop, progress)
    atomic_write(path, lambda f: f.write(text.encode("utf-8")))
    if progress:
        progress(1.0)
