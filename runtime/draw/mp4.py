"""The MP4 writer: raw RGBA frames piped to ffmpeg, and the errors of writing a picture.

This module owns finding ffmpeg (`find_ffmpeg`), the encoder's command line (H.264 in yuv420p,
padded to even sizes on white, ``+faststart``), the pipe that feeds it a
:class:`~mechc.runtime.draw.figure.Scene`'s frames, and the errors the CLI turns into
diagnostics: :class:`AnimationError` and its two kinds, :class:`EncoderMissing` (no ffmpeg,
raised before anything is drawn) and :class:`EncoderFailed` (ffmpeg ran and failed, with the
last line it said). ffmpeg writes a temporary file beside the target, through ``atomic_path``;
when it fails because of where the file goes (a full disk, a read-only folder) that is an
``OutputError``, as for every other format.

ffmpeg runs in a session of its own, so that Ctrl-C in a terminal reaches mechc only: mechc
then stops ffmpeg (it does not let it finish a partial video) and removes the temporary. The
same happens on SIGTERM and on any failure while the frames are drawn.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..files import atomic_path, output_error
from .figure import Scene
from .scene import Indices, Progress

__all__ = ["AnimationError", "EncoderFailed", "EncoderMissing", "find_ffmpeg", "write_mp4"]


class AnimationError(Exception):
    """A picture could not be written (the CLI turns these into diagnostics)."""


class EncoderMissing(AnimationError):
    """An MP4 was asked for and ffmpeg is not installed."""


class EncoderFailed(AnimationError):
    """ffmpeg ran but could not encode the video; ``detail`` is the end of what it said."""

    def __init__(self, message: str, detail: str = ""):
        super().__init__(message)
        self.detail = detail


def find_ffmpeg() -> str | None:
    """The ffmpeg program on PATH (None when it is not installed)."""
    return shutil.which("ffmpeg")


def _stop(proc: subprocess.Popen) -> None:
    """Kill ffmpeg and reap it, whatever state it is in."""
    with contextlib.suppress(OSError):
        proc.kill()
    with contextlib.suppress(OSError):
        if proc.stdin is not None:
            proc.stdin.close()
    proc.wait()


def write_mp4(scene: Scene, indices: Indices, path: Path, fps: float,
              progress: Progress | None) -> None:
    ffmpeg = find_ffmpeg()
    if ffmpeg is None:
        raise EncoderMissing("an MP4 needs ffmpeg, which is not installed")
    W, H = scene.size

    def encode(tmp: str) -> None:
        cmd = [ffmpeg, "-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo",
               "-pix_fmt", "rgba", "-s", f"{W}x{H}", "-r", f"{fps:g}", "-i", "-", "-an",
               "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2:color=white", "-c:v", "libx264",
               "-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4", tmp]
        with tempfile.TemporaryFile() as err:
            try:
                proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                        stderr=err, start_new_session=True)
            except OSError as exc:
                raise EncoderFailed(
                    f"ffmpeg could not be started: {exc.strerror or exc}") from exc
            stdin = proc.stdin
            assert stdin is not None  # stdin=PIPE
            broken = False
            try:
                frames = scene.frames(indices, progress)
                try:
                    for rgba in frames:
                        try:
                            stdin.write(np.ascontiguousarray(rgba).data.cast("B"))
                        except (BrokenPipeError, OSError):
                            broken = True
                            break
                finally:
                    frames.close()
                try:
                    stdin.close()
                except OSError:
                    broken = True
                rc = proc.wait()
            except BaseException:  # an interrupt, or drawing failed: stop ffmpeg, now
                _stop(proc)
                raise
            if rc != 0 or broken:
                err.seek(0)
                said = err.read().decode("utf-8", "replace").strip().splitlines()
                last = said[-1] if said else ""
                for code in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES):
                    if os.strerror(code).lower() in "\n".join(said).lower():
                        raise output_error(path, os.strerror(code), code)
                raise EncoderFailed(f"ffmpeg could not encode the video (exit status {rc})",
                                    last)

    atomic_path(path, encode)
