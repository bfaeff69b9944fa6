"""Frames of a vehicle in flight, for the environments' ``render()`` and for videos.

A frame (RGB, ``height`` x ``width``) has three parts:

- **the side view** (left): the world's X-Z plane around the reference, with the
  reference (a cross), the vehicle's recent path, and the vehicle: its centre of mass, its
  body x axis (the nose) and its body z axis;
- **the top view** (right): the vehicle from above in its own axes, body x up the frame:
  the body, each wing's stroke arc (the amplitude about the filtered bias beta_phi) and
  the wing at its stroke angle phi, drawn with the chord that its pitch psi shows from above
  (|sin psi| of the chord: a wing hanging vertically, psi = 0, is a line);
- **the readout**: time, each wing's filtered k_rot and psi0, beta_phi and the energy so far.

Drawn with Pillow (a dependency of matplotlib, so always present): a frame of the default
size takes about a millisecond, far below the 40 ms of wall time that a stroke cycle of the
nominal vehicle lasts. The environments call :meth:`Renderer.frame` on the state at the
end of each step, which is a cycle boundary, so the wing stands at the front of its stroke
(phi = beta_phi + A0): the arc shows where it flaps.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from .. import _core

#: The frame size (pixels): width, height.
DEFAULT_SIZE = (640, 360)
#: Half the side view's span (m), and how many past positions the path keeps.
VIEW_HALF_SPAN_M = 0.6
TRAIL = 150
#: The chord drawn in the top view, per wing span: a drawing proportion only (the model
#: gives the wing as its moments S1, S2 and its centre of pressure, not as a planform).
DRAWN_CHORD_PER_SPAN = 0.3

_BACKGROUND = (250, 250, 247)
_GRID = (225, 225, 220)
_INK = (40, 40, 40)
_REFERENCE = (200, 60, 40)
_PATH = (70, 120, 200)
_WING = (60, 150, 110)
_ARC = (180, 200, 190)


@dataclass(frozen=True)
class Pose:
    """What a frame shows of a vehicle at one instant."""

    time_s: float
    #: Position of the centre of mass and of the reference, world axes (m).
    position_m: np.ndarray
    reference_m: np.ndarray
    #: Body-to-world rotation matrix.
    rotation: np.ndarray
    #: Each wing's pitch psi (rad), right and left, or None where it is not known.
    psi: tuple[float, float] | None
    #: Each wing's filtered k_rot (N*m/rad) and psi0 (rad), and the filtered bias beta_phi (rad).
    krot: tuple[float, float]
    psi0: tuple[float, float]
    bias: float
    #: Energy spent so far (J).
    energy_J: float

    @staticmethod
    def of_state(state: Mapping[str, Any], reference_m: np.ndarray) -> Pose:
        """From a vehicle state as ``BatchEnv.state_json`` gives it."""
        wings = state["wings"]
        return Pose(
            time_s=state["time"],
            position_m=np.asarray(state["position"]),
            reference_m=np.asarray(reference_m),
            rotation=_rotation(state["attitude"]),
            psi=(wings[0]["psi"], wings[1]["psi"]),
            krot=(10.0 ** wings[0]["log10_krot"], 10.0 ** wings[1]["log10_krot"]),
            psi0=(wings[0]["psi0"], wings[1]["psi0"]),
            bias=state["bias"],
            energy_J=state["energy"]["stroke"] + state["energy"]["impedance"],
        )

    @staticmethod
    def of_history(history: Mapping[str, Any], k: int) -> Pose:
        """From row ``k`` of a flight's history (:func:`flapmav_env.study.flight.fly`), which
        records the attitude as roll, pitch and yaw (X-Y'-Z'') and not the wings' pitch."""
        h = {name: float(history[name][k]) for name in history}
        return Pose(
            time_s=h["t_s"],
            position_m=np.array([h["x_m"], h["y_m"], h["z_m"]]),
            reference_m=np.array([h["x_ref_m"], h["y_ref_m"], h["z_ref_m"]]),
            rotation=_rotation_xyz(h["roll"], h["pitch"], h["yaw"]),
            psi=None,
            krot=(h["krot_r"], h["krot_l"]),
            psi0=(h["psi0_r"], h["psi0_l"]),
            bias=h["bias"],
            energy_J=h["energy_J"],
        )


class Renderer:
    """Draws the frames of one vehicle and keeps its recent path."""

    def __init__(self, params: _core.Params | None = None, size: tuple[int, int] = DEFAULT_SIZE):
        width, height = size
        if width < 160 or height < 120:
            raise ValueError(f"size = {size} is outside the allowed range: at least (160, 120) pixels")
        self.params = params if params is not None else _core.Params()
        self.size = (width, height)
        self._path: deque[tuple[float, float]] = deque(maxlen=TRAIL)

    def record(self, pose: Pose) -> None:
        """Adds the vehicle's position to its path; a pose at time 0 (a new episode or
        flight) starts a new path."""
        if pose.time_s == 0.0:
            self._path.clear()
        self._path.append((float(pose.position_m[0]), float(pose.position_m[2])))

    def frame(self, pose: Pose) -> np.ndarray:
        """The frame of ``pose``, as an RGB uint8 array (height x width x 3)."""
        width, height = self.size
        image = Image.new("RGB", (width, height), _BACKGROUND)
        draw = ImageDraw.Draw(image)
        side = (0, 0, int(width * 0.6), height)
        top = (side[2], 0, width, int(height * 0.62))
        self._side_view(draw, side, pose)
        self._top_view(draw, top, pose)
        self._readout(draw, (side[2] + 8, top[3] + 4), pose)
        return np.asarray(image)

    def _side_view(self, draw: ImageDraw.ImageDraw, box: tuple[int, int, int, int], pose: Pose) -> None:
        x0, y0, x1, y1 = box
        ref = pose.reference_m
        scale = min(x1 - x0, y1 - y0) / (2 * VIEW_HALF_SPAN_M)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2

        def to_px(x: float, z: float) -> tuple[float, float]:
            return cx + (x - ref[0]) * scale, cy - (z - ref[2]) * scale

        step = 0.1  # a grid line every 10 cm, fixed to the world
        first = math.floor((ref[0] - VIEW_HALF_SPAN_M * (x1 - x0) / (y1 - y0)) / step)
        for k in range(first, first + int(2 * VIEW_HALF_SPAN_M * (x1 - x0) / (y1 - y0) / step) + 2):
            px = to_px(k * step, 0.0)[0]
            draw.line([(px, y0), (px, y1)], fill=_GRID)
        first = math.floor((ref[2] - VIEW_HALF_SPAN_M) / step)
        for k in range(first, first + int(2 * VIEW_HALF_SPAN_M / step) + 2):
            py = to_px(0.0, k * step)[1]
            draw.line([(x0, py), (x1, py)], fill=_GRID)
        if len(self._path) > 1:
            draw.line([to_px(x, z) for x, z in self._path], fill=_PATH, width=2)
        rx, rz = to_px(ref[0], ref[2])
        draw.line([(rx - 6, rz - 6), (rx + 6, rz + 6)], fill=_REFERENCE, width=2)
        draw.line([(rx - 6, rz + 6), (rx + 6, rz - 6)], fill=_REFERENCE, width=2)
        # The body's x and z axes in world X-Z (the rotation's first and third columns).
        rot = pose.rotation
        px, pz = pose.position_m[0], pose.position_m[2]
        length = 0.06  # drawn length of the axes (m): the vehicle itself is a few cm
        nose = to_px(px + length * rot[0, 0], pz + length * rot[2, 0])
        up = to_px(px + 0.6 * length * rot[0, 2], pz + 0.6 * length * rot[2, 2])
        centre = to_px(px, pz)
        draw.line([centre, nose], fill=_INK, width=3)
        draw.line([centre, up], fill=_WING, width=2)
        draw.ellipse([centre[0] - 4, centre[1] - 4, centre[0] + 4, centre[1] + 4], fill=_INK)
        draw.text((x0 + 6, y0 + 4), "side view (X-Z), grid 10 cm", fill=_INK)

    def _top_view(self, draw: ImageDraw.ImageDraw, box: tuple[int, int, int, int], pose: Pose) -> None:
        p = self.params
        x0, y0, x1, y1 = box
        span = p.wing_span
        scale = 0.42 * min(x1 - x0, y1 - y0) / span
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2 + 0.1 * (y1 - y0)
        amplitude, bias = p.stroke_amplitude, pose.bias
        phi = bias + amplitude  # a cycle boundary: the front of the stroke (§2.1)
        chord = DRAWN_CHORD_PER_SPAN * span
        # In body axes seen from above (x up the frame, y to the left): the right wing's
        # span points along (sin phi, -cos phi), the left wing's along (sin phi, cos phi).
        for side, mirror in ((0, 1.0), (1, -1.0)):
            psi = 0.0 if pose.psi is None else pose.psi[side]  # unknown: drawn edge-on
            arc = [
                (cx - mirror * span * scale * math.cos(a), cy - span * scale * math.sin(a))
                for a in np.linspace(bias - amplitude, bias + amplitude, 24)
            ]
            draw.line(arc, fill=_ARC, width=2)
            tip = (cx - mirror * span * scale * math.cos(phi), cy - span * scale * math.sin(phi))
            # The chord seen from above lies along the stroke direction (cos phi, sin phi).
            c = chord * abs(math.sin(psi)) * scale
            back = (-mirror * math.sin(phi) * c, math.cos(phi) * c)
            draw.polygon(
                [(cx, cy), tip, (tip[0] + back[0], tip[1] + back[1]), (cx + back[0], cy + back[1])],
                fill=_WING,
                outline=_INK,
            )
        draw.ellipse([cx - 5, cy - 12, cx + 5, cy + 12], fill=_INK)
        draw.text((x0 + 6, y0 + 4), "top view, body axes", fill=_INK)

    def _readout(self, draw: ImageDraw.ImageDraw, at: tuple[int, int], pose: Pose) -> None:
        krot, psi0 = pose.krot, pose.psi0
        lines = [
            f"t = {pose.time_s:.3f} s",
            f"k_rot = {krot[0]:.3e}, {krot[1]:.3e} N*m/rad",
            f"psi0 = {math.degrees(psi0[0]):.2f}, {math.degrees(psi0[1]):.2f} deg",
            f"beta_phi = {math.degrees(pose.bias):.2f} deg",
            f"energy = {pose.energy_J:.4f} J",
        ]
        draw.multiline_text(at, "\n".join(lines), fill=_INK, spacing=4)


def _rotation(attitude: list[float]) -> np.ndarray:
    """The rotation matrix of a unit quaternion stored as [x, y, z, w] (nalgebra's order)."""
    x, y, z, w = attitude
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _rotation_xyz(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rx(roll) Ry(pitch) Rz(yaw): the intrinsic X-Y'-Z'' angles of the flight logs (§3.1)."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rx @ ry @ rz


def history_frames(
    history: Mapping[str, Any], params: _core.Params | None = None, size: tuple[int, int] = DEFAULT_SIZE
) -> list[np.ndarray]:
    """One frame per row of a flight's history (:func:`flapmav_env.study.flight.fly`: a row per
    stroke cycle), with the path so far."""
    renderer = Renderer(params, size)
    frames = []
    for k in range(len(history["t_s"])):
        pose = Pose.of_history(history, k)
        renderer.record(pose)
        frames.append(renderer.frame(pose))
    return frames


def video(frames: list[np.ndarray], path: str, fps: float) -> None:
    """Writes ``frames`` as a video file (MP4 or GIF by the suffix of ``path``), through
    moviepy (the ``video`` extra)."""
    try:
        from moviepy import ImageSequenceClip
    except ImportError as e:
        raise RuntimeError("writing a video needs moviepy: pip install 'flapmav[video]'") from e
    clip = ImageSequenceClip(frames, fps=fps)
    if path.lower().endswith(".gif"):
        clip.write_gif(path, fps=fps, logger=None)
    else:
        clip.write_videofile(path, fps=fps, logger=None)
    clip.close()


#: The animation of the flight page (docs/results/flight.md): its frames' scale, its length (s) and its frame rate.
ANIMATION_SCALE = 0.5
ANIMATION_S = 4.0
ANIMATION_FPS = 12.5


def side_by_side(flights: dict[str, list[np.ndarray]], path: str, fps: float) -> None:
    """Flights of one maneuver side by side, each under its name, as a small GIF: the first
    ANIMATION_S of wall time, at ANIMATION_FPS and ANIMATION_SCALE (a few hundred kB). A
    shorter flight holds its last frame."""
    n = min(max(len(f) for f in flights.values()), int(ANIMATION_S * fps))
    step = max(1, round(fps / ANIMATION_FPS))
    frames = []
    for k in range(0, n, step):
        halves = []
        for name, film in flights.items():
            f = Image.fromarray(film[min(k, len(film) - 1)])
            small = f.resize((int(f.width * ANIMATION_SCALE), int(f.height * ANIMATION_SCALE)))
            ImageDraw.Draw(small).text((4, small.height - 14), name, fill=_REFERENCE)
            halves.append(np.asarray(small))
        frames.append(np.concatenate(halves, axis=1))
    video(frames, path, fps / step)


def tile(frames: list[np.ndarray], columns: int | None = None) -> np.ndarray:
    """Frames of one size side by side in a grid (``columns`` wide; by default as square
    as the count allows), the empty cells blank."""
    if not frames:
        raise ValueError("tile needs at least one frame")
    n = len(frames)
    cols = columns or math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    h, w, c = frames[0].shape
    out = np.full((rows * h, cols * w, c), 255, dtype=np.uint8)
    for k, f in enumerate(frames):
        r, q = divmod(k, cols)
        out[r * h : (r + 1) * h, q * w : (q + 1) * w] = f
    return out
