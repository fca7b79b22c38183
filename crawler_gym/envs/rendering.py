"""Drawing of a crawler before its step (pygame), and whole rendered episodes written as GIF or MP4.

``CrawlerRenderer`` draws one crawler of a ``BatchSimulator`` into an ``(height, width, 3)`` uint8 frame: the
tile floor, the concrete step, the belt outline with its sprockets, the belt reference points (contact points
marked: green sticking, red slipping), the contact force arrows of the last substep, the CG, a line of text and a
legend (a 100 N arrow at the drawing scale, the point colours) in the lower-left corner.
``rgb_array`` needs no display (pygame draws into an off-screen surface); ``human`` opens a pygame window, or
falls back to SDL's dummy video driver (no window) where there is no display.

``render_episode`` runs one episode of ``CrawlerStep-v0`` with a policy and writes it to a file: GIF through
Pillow (the ``render`` extra), MP4 through moviepy (the ``video`` extra: ``pip install crawler_gym[video]``).
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from gymnasium.error import DependencyNotInstalled

from ..physics import BatchSimulator, kernel

if TYPE_CHECKING:
    import gymnasium as gym
    import pygame

#: Drawing scale [px per m] for the default 640 px width (scaled with the width).
_PX_PER_M = 320.0
#: Length of a contact force arrow [m of drawing per N]: the weight of the crawler (245 N) would be 0.25 m.
_M_PER_N = 0.001

_SKY = (236, 242, 248)
_TILE = (196, 186, 166)
_CONCRETE = (150, 150, 150)
_SLICK = (150, 175, 200)  # a low-friction patch
_EDGE = (90, 90, 90)
_BODY = (60, 64, 72)
_BELT = (25, 25, 25)
_WHEEL = (120, 124, 132)
_POINT = (170, 170, 170)
_STICK = (40, 170, 60)
_SLIP = (220, 50, 40)
_FORCE = (30, 90, 220)
_TEXT = (20, 20, 20)


def _has_display() -> bool:
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


class MissingExtraError(ImportError, DependencyNotInstalled):
    """An optional dependency is missing; the one-line message names what needs it and the extra that installs it.

    An ``ImportError`` (``name`` is the missing package) and gymnasium's ``DependencyNotInstalled``, so code that
    catches either sees it; ``extra`` is the extra's name (the CLI prints the message alone for these)."""

    def __init__(self, feature: str, package: str, extra: str) -> None:
        super().__init__(f'{feature} needs {package}: pip install "crawler_gym[{extra}]"', name=package)
        self.extra = extra


def _import_pygame():
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as exc:
        raise MissingExtraError("rendering", "pygame", "render") from exc
    return pygame


class CrawlerRenderer:
    """Frames of crawler ``b`` of a ``BatchSimulator``; ``render_mode`` "rgb_array" (return frames) or "human"
    (also show them in a window, at ``fps``)."""

    def __init__(self, width: int = 640, height: int = 400, render_mode: str = "rgb_array", fps: float = 50) -> None:
        if render_mode not in ("rgb_array", "human"):
            raise ValueError(f"render_mode must be 'rgb_array' or 'human', got {render_mode!r}")
        if width < 64 or height < 64:
            raise ValueError(f"frame size must be at least 64 x 64 px, got {width} x {height}")
        self.pg = _import_pygame()
        self.width, self.height = int(width), int(height)
        self.render_mode = render_mode
        self.fps = fps
        self.scale = _PX_PER_M * self.width / 640.0
        self.surface = self.pg.Surface((self.width, self.height))
        self.window: pygame.Surface | None = None
        self.clock: pygame.time.Clock | None = None
        self._font: pygame.font.Font | Literal[False] | None = None  # False: a pygame build without fonts
        self._small_font: pygame.font.Font | None = None
        self.legend_rect: tuple[int, int, int, int] | None = None
        self._x_left: float | None = None
        self._scen: tuple[float, float] | None = None
        self._z_base = 0.0  # world height drawn at the floor line [m] (general terrain: the height under the CG)

    # ---------------------------------------------------------------------------------------------- terrain
    def _draw_step(self, x_left: float, view: float, sx: float, sh: float) -> None:
        """The step task's terrain: the floor, then the step as a block from the face to beyond the view."""
        draw, surf = self.pg.draw, self.surface
        floor = np.array([[x_left - 1, 0.0], [x_left + view + 1, 0.0], [x_left + view + 1, -5], [x_left - 1, -5]])
        draw.polygon(surf, _TILE, self._px(floor, x_left))
        if sh > 0:
            step = np.array([[sx, -5.0], [sx, sh], [x_left + view + 1, sh], [x_left + view + 1, -5.0]])
            draw.polygon(surf, _CONCRETE, self._px(step, x_left))
            top = np.array([[sx, 0.0], [sx, sh], [x_left + view + 1, sh]])
            draw.lines(surf, _EDGE, False, self._px(top, x_left), 2)
        draw.line(surf, _EDGE, *self._px(np.array([[x_left - 1, 0.0], [min(sx, x_left + view + 1), 0.0]]), x_left), 2)

    def _draw_terrain(self, terrain: Any, x_left: float, view: float) -> None:
        """A general ``Terrain`` profile within the view: each segment a filled column down to below the frame,
        coloured by its surface (concrete-like for mu_d >= 1, tile-like otherwise, darker for slippery
        patches), and the profile line on top."""
        draw, surf = self.pg.draw, self.surface
        v = terrain.vertices
        lo_x, hi_x = x_left - 0.5, x_left + view + 0.5
        ext = np.vstack([[min(lo_x, v[0, 0] - 1.0), v[0, 1]], v, [max(hi_x, v[-1, 0] + 1.0), v[-1, 1]]])
        surfaces = (terrain.surfaces[0], *terrain.surfaces, terrain.surfaces[-1])
        bottom = self._z_base - 5.0
        for k in range(len(ext) - 1):
            (ax, az), (bx, bz) = ext[k], ext[k + 1]
            if bx < lo_x or ax > hi_x or bx <= ax:
                continue
            mu = surfaces[k].mu_d
            colour = _CONCRETE if mu >= 1.0 else (_TILE if mu >= 0.45 else _SLICK)
            poly = np.array([[ax, bottom], [ax, az], [bx, bz], [bx, bottom]])
            draw.polygon(surf, colour, self._px(poly, x_left))
        keep = (ext[:, 0] >= lo_x - 2.0) & (ext[:, 0] <= hi_x + 2.0)
        idx = np.flatnonzero(keep)
        if len(idx) >= 1:
            a, z = max(idx[0] - 1, 0), min(idx[-1] + 2, len(ext))
            draw.lines(surf, _EDGE, False, self._px(ext[a:z], x_left), 2)

    # ---------------------------------------------------------------------------------------------- camera
    def _camera(self, cg_x: float, step_x: float) -> float:
        """Left edge of the view [m]: fixed relative to the step while the CG stays well inside the view."""
        view = self.width / self.scale
        x_left = step_x - 0.52 * view
        margin = 0.25 * view
        if cg_x < x_left + margin:
            x_left = cg_x - margin
        elif cg_x > x_left + view - margin:
            x_left = cg_x - view + margin
        return x_left

    def _px(self, pts: np.ndarray, x_left: float) -> list[tuple[float, float]]:
        ground_px = self.height - 0.2 * self.height
        px = (pts[..., 0] - x_left) * self.scale
        py = ground_px - (pts[..., 1] - self._z_base) * self.scale
        return list(zip(px.tolist(), py.tolist(), strict=True))

    # ------------------------------------------------------------------------------------------------ draw
    def draw(self, sim: BatchSimulator, b: int = 0, info: dict[str, Any] | None = None) -> np.ndarray:
        """The frame of crawler ``b`` as a (height, width, 3) uint8 array."""
        pg = self.pg
        surf = self.surface
        draw = pg.draw
        sx, sh = float(sim.scen[b, 0]), float(sim.scen[b, 1])
        cg = sim.state[b, :2]
        view = self.width / self.scale
        terrain = sim.terrains[b]
        surf.fill(_SKY)
        if terrain is None:  # the step task: camera fixed on the step while the crawler is in view
            self._z_base = 0.0
            x_left = self._camera(float(cg[0]), sx)
            self._draw_step(x_left, view, sx, sh)
        else:  # general terrain: the camera follows the crawler (and the terrain height under it)
            x_left = float(cg[0]) - 0.4 * view
            self._z_base = float(terrain.height(float(cg[0])))
            self._draw_terrain(terrain, x_left, view)

        # Body: the belt outline filled, sprockets, belt line.
        outline = sim.outline_world(128)[b]
        poly = self._px(outline, x_left)
        draw.polygon(surf, _BODY, poly)
        g = sim.params.geometry
        for centre, radius in ((sim.rear_sprocket[b], g.rear_radius), (sim.front_sprocket[b], g.front_radius)):
            c = self._px(centre[None], x_left)[0]
            draw.circle(surf, _WHEEL, c, max(2.0, 0.8 * radius * self.scale))
            draw.circle(surf, _BELT, c, 2.0)
        draw.lines(surf, _BELT, True, poly, 3)

        # Reference points (contact state colours) and contact force arrows.
        pts = self._px(sim.points_world()[b], x_left)
        state = sim.contact[b]
        for i, p in enumerate(pts):
            colour = _STICK if state[i] == 1 else (_SLIP if state[i] == 2 else _POINT)
            draw.circle(surf, colour, p, 3.0 if state[i] else 1.8)
        forces = sim.contact_forces_world()[b]
        out = sim.out[b]
        for i in range(out.shape[0]):  # the shoes, then every edge slot
            if out[i, kernel.O_FN] <= 0.0:
                continue
            base = np.array([out[i, kernel.O_X], out[i, kernel.O_Z]])
            self._arrow(base, base + _M_PER_N * forces[i], x_left)

        # CG: the usual quartered disc.
        c = self._px(cg[None], x_left)[0]
        r = 6
        draw.circle(surf, (255, 255, 255), c, r)
        draw.circle(surf, (0, 0, 0), c, r, 1)
        rect = pg.Rect(c[0] - r, c[1] - r, 2 * r, 2 * r)
        draw.arc(surf, (0, 0, 0), rect, 0, math.pi / 2, r)
        draw.arc(surf, (0, 0, 0), rect, math.pi, 3 * math.pi / 2, r)

        self._text(sim, b, info)
        self._legend()
        frame = np.transpose(np.array(pg.surfarray.pixels3d(surf)), (1, 0, 2))
        return np.ascontiguousarray(frame, dtype=np.uint8)

    def _arrow(self, a: np.ndarray, b: np.ndarray, x_left: float) -> None:
        self._arrow_px(*self._px(np.stack([a, b]), x_left))

    def _arrow_px(self, start: tuple[float, float], end: tuple[float, float]) -> None:
        (ax, ay), (bx, by) = start, end
        self.pg.draw.line(self.surface, _FORCE, (ax, ay), (bx, by), 2)
        ln = math.hypot(bx - ax, by - ay)
        if ln < 4:
            return
        ux, uy = (bx - ax) / ln, (by - ay) / ln
        head = min(6.0, 0.4 * ln)
        left = (bx - head * (ux + 0.5 * uy), by - head * (uy - 0.5 * ux))
        right = (bx - head * (ux - 0.5 * uy), by - head * (uy + 0.5 * ux))
        self.pg.draw.polygon(self.surface, _FORCE, [(bx, by), left, right])

    #: Force of the legend's arrow [N] (drawn at the frame's scale, like every contact force arrow).
    LEGEND_FORCE_N = 100.0

    def _legend(self) -> None:
        """One row in the floor's lower-left corner: a contact-force arrow of ``LEGEND_FORCE_N`` at the drawing's
        scale, and the sticking / slipping point colours. Its box is ``self.legend_rect`` (x, y, w, h) [px];
        None where the frame is too small for it (< 300 px wide or < 150 px high)."""
        self.legend_rect = None
        if self.width < 300 or self.height < 150:
            return
        fonts = self._fonts()
        if fonts is None:
            return
        pg, surf, font = self.pg, self.surface, fonts[1]
        x, y0 = 8, self.height - 8 - font.get_height()
        cy = y0 + font.get_height() // 2
        length = _M_PER_N * self.LEGEND_FORCE_N * self.scale
        items: list[tuple[str, Any]] = [
            (f"contact force ({self.LEGEND_FORCE_N:.0f} N)", ("arrow", length)),
            ("sticking", ("dot", _STICK)),
            ("slipping", ("dot", _SLIP)),
        ]
        for label, (kind, arg) in items:
            if kind == "arrow":
                self._arrow_px((x, cy), (x + arg, cy))
                x += int(arg) + 5
            else:
                pg.draw.circle(surf, arg, (x + 4, cy), 3.0)
                x += 11
            text = font.render(label, True, _TEXT)
            surf.blit(text, (x, y0))
            x += text.get_width() + 12
        self.legend_rect = (0, y0 - 4, x, self.height - (y0 - 4))

    def _fonts(self) -> tuple[pygame.font.Font, pygame.font.Font] | None:
        """The (text, legend) fonts, loaded on first use; None where pygame has no font module."""
        pg = self.pg
        if self._font is None:
            try:
                pg.font.init()
                self._font = pg.font.Font(None, max(14, int(self.height * 0.05)))
                self._small_font = pg.font.Font(None, max(13, int(self.height * 0.04)))
            except Exception:  # pragma: no cover - a pygame build without its font module
                self._font = False
        if not self._font or self._small_font is None:
            return None
        return self._font, self._small_font

    def _text(self, sim: BatchSimulator, b: int, info: dict[str, Any] | None) -> None:
        fonts = self._fonts()
        if fonts is None:
            return
        line = (
            f"t {sim.time[b]:5.2f} s   belt {sim.belt[b, 1]:+.2f} m/s (cmd {sim.belt[b, 2]:+.2f})   "
            f"pitch {math.degrees(sim.state[b, 2]):+5.1f} deg   "
            + (f"step {1000 * sim.scen[b, 1]:.0f} mm" if sim.terrains[b] is None else f"x {sim.state[b, 0]:.2f} m")
        )
        if info and info.get("is_success"):
            line += "   CLIMBED"
        elif info and (info.get("tipped") or info.get("backed_off")):
            line += "   FAILED"
        self.surface.blit(fonts[0].render(line, True, _TEXT), (8, 6))

    # ------------------------------------------------------------------------------------------- output
    def render(self, sim: BatchSimulator, b: int = 0, info: dict[str, Any] | None = None) -> np.ndarray | None:
        """The frame (rgb_array), or show it and return None (human)."""
        frame = self.draw(sim, b, info)
        if self.render_mode == "rgb_array":
            return frame
        self.show()
        return None

    def show(self) -> None:
        """Blit the last drawn frame to the window (created on first use) and keep the frame rate."""
        pg = self.pg
        if self.window is None or self.clock is None:
            if not _has_display():
                os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
            pg.display.init()
            pg.display.set_caption("CrawlerStep-v0")
            self.window = pg.display.set_mode((self.width, self.height))
            self.clock = pg.time.Clock()
        pg.event.pump()
        self.window.blit(self.surface, (0, 0))
        pg.display.flip()
        self.clock.tick(self.fps)

    def close(self) -> None:
        if self.window is not None:
            self.pg.display.quit()
            self.window = None


# ---------------------------------------------------------------------------------------------------------------
# Whole episodes to files
# ---------------------------------------------------------------------------------------------------------------


def _image_sequence_clip() -> Any:
    """moviepy's ``ImageSequenceClip`` (moviepy 2, else 1.x); ``MissingExtraError`` without moviepy."""
    try:
        from moviepy import ImageSequenceClip
    except ImportError:
        try:
            from moviepy.editor import ImageSequenceClip  # moviepy 1.x
        except ImportError as exc:
            raise MissingExtraError("MP4 output", "moviepy", "video") from exc
    return ImageSequenceClip


def write_video(frames: list[np.ndarray], path: str | Path, fps: float) -> Path:
    """Write ``frames`` as a GIF (Pillow) or an MP4 (moviepy) depending on ``path``'s suffix."""
    path = Path(path)
    if not frames:
        raise ValueError("write_video: no frames")
    suffix = path.suffix.lower()
    if suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        # GIF frame times are in 10 ms units: round the duration to them.
        duration = max(20, int(round(100.0 / fps)) * 10)
        images[0].save(path, save_all=True, append_images=images[1:], duration=duration, loop=0, optimize=False)
    elif suffix == ".mp4":
        clip = _image_sequence_clip()(list(frames), fps=fps)
        clip.write_videofile(str(path), codec="libx264", audio=False, logger=None)
        clip.close()
    else:
        raise ValueError(f"video format must be 'gif' or 'mp4', got {suffix!r}")
    return path


def _rgb_frame(env: gym.Env[Any, Any]) -> np.ndarray:
    """The frame ``env.render()`` returns in ``rgb_array`` mode."""
    frame = env.render()
    if not isinstance(frame, np.ndarray):
        raise TypeError(f"render() of an rgb_array env must return an array, got {type(frame).__name__}")
    return frame


def render_episode(
    step_height: float,
    policy: Any = "baseline",
    out_dir: str | Path = ".",
    fmt: str = "gif",
    seed: int = 0,
    fps: float | None = None,
    options: dict[str, Any] | None = None,
    max_steps: int | None = None,
    width: int = 640,
    height: int = 400,
    **env_kwargs: Any,
) -> Path:
    """Run one ``CrawlerStep-v0`` episode on a step of ``step_height`` [m] and write it to ``out_dir``.

    Args:
        step_height: the step height [m] (a reset option, so within [0, 0.4]).
        policy: "baseline" (constant ``params.baseline_speed``), a path to an SB3 PPO zip (with an optional
            ``vecnormalize.pkl`` beside it, see ``crawler_gym.policies.load_policy``), or any object with SB3's
            ``predict(obs, state, episode_start, deterministic)``.
        out_dir: output folder (created).
        fmt: "gif" or "mp4".
        seed: reset seed (draws the options not given: friction pairs, start gap).
        fps: frames per second of the file; None: 25 for GIF (every other control step), the control rate for MP4.
        options: further reset options (``step_friction``, ``ground_friction``, ``start_gap``).
        max_steps: stop after this many steps (default: the registered time limit).
        width, height: frame size [px].
        env_kwargs: further ``CrawlerStepEnv`` arguments.

    Returns the path of the written file, ``crawler_step_<h>mm_<policy>_seed<seed>.<fmt>``."""
    import gymnasium as gym

    from ..policies import ConstantSpeedPolicy, Policy, load_policy

    fmt = fmt.lower().lstrip(".")
    if fmt not in ("gif", "mp4"):
        raise ValueError(f"fmt must be 'gif' or 'mp4', got {fmt!r}")
    # A missing extra fails now, before the policy loads and the episode runs.
    _import_pygame()
    if fmt == "mp4":
        _image_sequence_clip()
    actor: Policy
    if isinstance(policy, str) and policy == "baseline":
        name, actor = "baseline", ConstantSpeedPolicy(params=env_kwargs.get("params"))
    elif isinstance(policy, (str, os.PathLike)):
        name, actor = Path(policy).stem, load_policy(policy)
    elif hasattr(policy, "predict"):
        name, actor = type(policy).__name__.lower(), policy
    else:
        raise ValueError(f"policy must be 'baseline', a path to an SB3 zip or an object with predict(), got {policy!r}")
    kwargs: dict[str, Any] = {"render_mode": "rgb_array", "width": width, "height": height, **env_kwargs}
    if max_steps is not None:
        kwargs["max_episode_steps"] = int(max_steps)
    env = gym.make("crawler_gym:CrawlerStep-v0", **kwargs)
    try:
        control_fps = env.metadata["render_fps"]
        fps = float(fps or (min(25.0, control_fps) if fmt == "gif" else control_fps))
        every = max(1, int(round(control_fps / fps)))
        fps = control_fps / every
        obs, info = env.reset(seed=seed, options={**(options or {}), "step_height": step_height})
        frames = [_rgb_frame(env)]
        state, start, k = None, np.ones(1, dtype=bool), 0
        while True:
            action, state = actor.predict(obs, state=state, episode_start=start, deterministic=True)
            start = np.zeros(1, dtype=bool)
            obs, _, terminated, truncated, info = env.step(action)
            k += 1
            done = terminated or truncated
            if k % every == 0 or done:
                frames.append(_rgb_frame(env))
            if done:
                break
        if info.get("is_success"):  # hold the last frame half a second
            frames.extend([frames[-1]] * int(round(fps / 2)))
    finally:
        env.close()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"crawler_step_{1000 * step_height:.0f}mm_{name}_seed{seed}.{fmt}"
    return write_video(frames, path, fps)
