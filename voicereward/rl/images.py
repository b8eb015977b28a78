"""Table images: what the robot's lower camera sees of the table it carries with a human.

The paper's NAO images are not public, so this module renders its own and loads a user's real
ones. Every image is **128 x 170 RGB, height x width** (:data:`IMAGE_SHAPE`, HWC, uint8).

**Classes.** One class per *human action state*, ordered by the height difference they show
(:data:`STATES`; index ``i`` shows ``d = i - 2`` levels):

=========  ===  =============================================================
state      d    what the camera sees
=========  ===  =============================================================
downdown   -2   the human's (far) end lowered a lot: the table top falls away
down       -1   far end lowered a little
keep        0   balanced: the table top is level
up         +1   far end raised a little: more of the top faces the camera
upup       +2   far end raised a lot
=========  ===  =============================================================

**Scene.** The table is a 31 x 23 x 6 cm box. The robot holds the near end, so that end is
fixed relative to its camera (bending its knees moves both); the human's far end is
``d * level_cm`` higher, i.e. the box pitches about its near top edge. A pinhole camera
(NAO's lower camera: about 61 degrees horizontal field of view, pitched down) sits behind and
above the near edge. Only the table's tilt separates the classes.

**Nuisance.** Scaled by ``nuisance`` in [0, 1] (0 gives one fixed clean view per class, the
"easy" setting): camera height, distance, lateral offset, pitch, yaw and roll; focal length
(scale); table colour; floor and wall colours and horizon; background clutter; light
direction, brightness, contrast and colour cast; blur; sensor noise. Each image draws its own
nuisance from a generator seeded by ``(seed, split, state, index)``, so a split is fixed by
its seed and the train and test images never coincide.

**Real images.** :func:`load_image_folder` reads a folder with one sub-folder per state
(``up/ keep/ down/ upup/ downdown/``), resizes to 128 x 170, and :func:`split_bank` makes a
fixed, stratified train/test split by seed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFilter

from voicereward.errors import UserError

IMAGE_HEIGHT = 128
IMAGE_WIDTH = 170
IMAGE_SHAPE = (IMAGE_HEIGHT, IMAGE_WIDTH, 3)
"""Shape of every table image: height, width, RGB channels (uint8)."""

STATES = ("downdown", "down", "keep", "up", "upup")
"""Human action states, ordered by the height difference ``d = index - 2`` they show."""

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")

_SPLIT_IDS = {"train": 0, "test": 1}
_SUPERSAMPLE = 2  # draw at 2x and downscale: anti-aliased edges


def state_level(state_index: int) -> int:
    """Height difference ``d`` (in levels, far end minus near end) shown by a state's images."""
    return state_index - len(STATES) // 2


@dataclass(frozen=True)
class SceneConfig:
    """Geometry of the rendered scene; lengths in cm, angles in degrees.

    :param table_length_cm: span of the table between the robot and the human
    :param table_width_cm: extent across the camera's view
    :param table_thickness_cm: height of the box
    :param level_cm: how much higher the human's end is per level of ``d``
    :param camera_height_cm: camera height above the table's near top edge
    :param camera_back_cm: horizontal distance from the camera to the table's near edge
    :param camera_pitch_deg: camera pitch below the horizontal
    :param horizontal_fov_deg: horizontal field of view of the camera
    """

    table_length_cm: float = 31.0
    table_width_cm: float = 23.0
    table_thickness_cm: float = 6.0
    level_cm: float = 5.0
    camera_height_cm: float = 18.0
    camera_back_cm: float = 22.0
    camera_pitch_deg: float = 30.0
    horizontal_fov_deg: float = 60.9


@dataclass(frozen=True)
class ImageBank:
    """Images with their state labels.

    :param images: uint8 array of shape ``(N, 128, 170, 3)``
    :param labels: int64 array of shape ``(N,)``, indices into :data:`STATES`
    """

    images: np.ndarray
    labels: np.ndarray

    def __len__(self) -> int:
        return len(self.labels)

    def indices_of(self, state_index: int) -> np.ndarray:
        """Positions of the images of one state."""
        return np.flatnonzero(self.labels == state_index)

    def counts(self) -> dict[str, int]:
        """Number of images per state name."""
        return {name: int((self.labels == i).sum()) for i, name in enumerate(STATES)}


@dataclass(frozen=True)
class TableImages:
    """A fixed train/test split: the agent trains on ``train`` and is judged on ``test``."""

    train: ImageBank
    test: ImageBank


# --- geometry ---------------------------------------------------------------------------------


def _rotation_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rotation_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rotation_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def table_corners(level: int, scene: SceneConfig) -> np.ndarray:
    """The box's 8 corners in world coordinates (x right, y up, z away from the robot).

    The near top edge lies on ``z = 0, y = 0``; the box pitches about it so that the far top
    edge is ``level * level_cm`` higher. Corner ``k`` has bits (x, y, z) = (k & 1, k & 2, k & 4):
    right, bottom, far.
    """
    length, half_width = scene.table_length_cm, scene.table_width_cm / 2
    rise = float(np.clip(level * scene.level_cm, -0.9 * length, 0.9 * length))
    pitch = math.asin(rise / length)
    corners = np.array(
        [
            [half_width if k & 1 else -half_width, -scene.table_thickness_cm if k & 2 else 0.0]
            + [length if k & 4 else 0.0]
            for k in range(8)
        ]
    )
    # Positive pitch raises the far end: rotate (y, z) by +pitch about the x axis.
    return corners @ _rotation_x(-pitch).T


# Faces as corner indices in counter-clockwise order seen from outside the box.
_FACES = {
    "top": (0, 4, 5, 1),
    "bottom": (2, 3, 7, 6),
    "near": (0, 1, 3, 2),
    "far": (4, 6, 7, 5),
    "left": (0, 2, 6, 4),
    "right": (1, 5, 7, 3),
}


@dataclass(frozen=True)
class _Camera:
    position: np.ndarray  # world coordinates, cm
    world_to_camera: np.ndarray  # rows: camera right, down, forward in world coordinates
    focal_px: float


def _camera(scene: SceneConfig, jitter: dict[str, float]) -> _Camera:
    pitch = math.radians(scene.camera_pitch_deg + jitter["pitch_deg"])
    # Camera axes (right, down, forward) for a camera looking along +z, pitched down.
    base = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    tilt = _rotation_x(pitch)  # rotates forward (+z) towards -y
    axes = base @ tilt.T
    axes = axes @ _rotation_y(math.radians(jitter["yaw_deg"])).T
    roll = _rotation_z(math.radians(jitter["roll_deg"]))
    axes = roll @ axes
    position = np.array(
        [
            jitter["lateral_cm"],
            scene.camera_height_cm + jitter["height_cm"],
            -(scene.camera_back_cm + jitter["back_cm"]),
        ]
    )
    focal = (IMAGE_WIDTH / 2) / math.tan(math.radians(scene.horizontal_fov_deg) / 2)
    return _Camera(position, axes, focal * jitter["scale"])


def _project(points: np.ndarray, camera: _Camera, shift_px: tuple[float, float]) -> np.ndarray:
    """Pixel coordinates (u, v) of world points; depth is clamped so nothing flips behind."""
    local = (points - camera.position) @ camera.world_to_camera.T
    depth = np.maximum(local[:, 2], 1.0)
    u = camera.focal_px * local[:, 0] / depth + IMAGE_WIDTH / 2 + shift_px[0]
    v = camera.focal_px * local[:, 1] / depth + IMAGE_HEIGHT / 2 + shift_px[1]
    return np.stack([u, v], axis=1)


# --- one image ---------------------------------------------------------------------------------

_TABLE_COLOURS = np.array(
    [[150, 105, 60], [190, 150, 100], [120, 80, 45], [215, 210, 200], [90, 90, 95], [60, 100, 150]],
    dtype=float,
)


def _draw_nuisance(rng: np.random.Generator, amount: float) -> dict[str, float]:
    """Random scene and sensor variation; ``amount = 0`` gives the canonical clean view."""

    def sym(half_range: float) -> float:
        return float(rng.uniform(-half_range, half_range)) * amount

    return {
        "height_cm": sym(0.3),
        "back_cm": sym(0.3),
        "lateral_cm": sym(1.5),
        "pitch_deg": sym(2.0),
        "yaw_deg": sym(4.0),
        "roll_deg": sym(3.0),
        "scale": 1.0 + sym(0.02),
        "shift_u": sym(6.0),
        "shift_v": sym(4.0),
        "brightness": 1.0 + sym(0.2),
        "contrast": 1.0 + sym(0.15),
        "blur": float(rng.uniform(0.0, 0.8)) * amount,
        "noise": float(rng.uniform(0.0, 6.0)) * amount,
        "horizon": sym(18.0),
        "light_x": sym(0.4),
        "clutter": float(rng.integers(0, 7)) if amount > 0 else 0.0,
    }


def _jitter_colour(rng: np.random.Generator, base: np.ndarray, amount: float) -> np.ndarray:
    return np.clip(base + rng.uniform(-40, 40, size=3) * amount, 0, 255)


def _draw_background(
    draw: ImageDraw.ImageDraw, rng: np.random.Generator, jit: dict[str, float], amount: float
) -> None:
    size_w, size_h = IMAGE_WIDTH * _SUPERSAMPLE, IMAGE_HEIGHT * _SUPERSAMPLE
    floor = _jitter_colour(rng, np.array([110.0, 110.0, 105.0]), amount * 1.2)
    wall = _jitter_colour(rng, np.array([200.0, 195.0, 185.0]), amount * 1.2)
    horizon = max(1, int((22 + jit["horizon"]) * _SUPERSAMPLE))
    draw.rectangle([0, 0, size_w, horizon], fill=tuple(int(c) for c in wall))
    draw.rectangle([0, horizon, size_w, size_h], fill=tuple(int(c) for c in floor))
    for _ in range(int(jit["clutter"])):
        colour = tuple(int(c) for c in rng.uniform(0, 255, size=3))
        x0, y0 = rng.uniform(0, size_w), rng.uniform(0, size_h)
        w, h = rng.uniform(8, 60) * _SUPERSAMPLE, rng.uniform(8, 40) * _SUPERSAMPLE
        box = [x0, y0, x0 + w, y0 + h]
        if rng.random() < 0.5:
            draw.rectangle(box, fill=colour)
        else:
            draw.ellipse(box, fill=colour)


def _draw_table(
    draw: ImageDraw.ImageDraw,
    corners_px: np.ndarray,
    corners_world: np.ndarray,
    camera_position: np.ndarray,
    colour: np.ndarray,
    light: np.ndarray,
) -> None:
    centre = corners_world.mean(axis=0)
    for face in _FACES.values():
        pts = corners_world[list(face)]
        normal = np.cross(pts[1] - pts[0], pts[3] - pts[0])
        normal /= np.linalg.norm(normal)
        if np.dot(normal, pts.mean(axis=0) - centre) < 0:  # make the normal point outwards
            normal = -normal
        if np.dot(normal, camera_position - pts.mean(axis=0)) <= 0:
            continue  # back face: a convex box needs no depth sorting beyond this
        shade = 0.45 + 0.55 * max(0.0, float(np.dot(normal, light)))
        fill = tuple(int(c) for c in np.clip(colour * shade, 0, 255))
        polygon = [tuple(p * _SUPERSAMPLE) for p in corners_px[list(face)]]
        draw.polygon(polygon, fill=fill, outline=tuple(int(c * 0.6) for c in fill))


def render_table_image(
    state_index: int,
    rng: np.random.Generator,
    nuisance: float = 1.0,
    scene: SceneConfig | None = None,
) -> np.ndarray:
    """Render one 128 x 170 x 3 uint8 image of the table in a human action state.

    :param state_index: index into :data:`STATES`
    :param rng: source of all nuisance variation for this image
    :param nuisance: 0 for the clean canonical view, 1 for the full variation
    :param scene: geometry; defaults to :class:`SceneConfig`
    """
    scene = scene or SceneConfig()
    jit = _draw_nuisance(rng, nuisance)
    canvas = Image.new("RGB", (IMAGE_WIDTH * _SUPERSAMPLE, IMAGE_HEIGHT * _SUPERSAMPLE))
    draw = ImageDraw.Draw(canvas)
    _draw_background(draw, rng, jit, nuisance)

    corners = table_corners(state_level(state_index), scene)
    camera = _camera(scene, jit)
    corners_px = _project(corners, camera, (jit["shift_u"], jit["shift_v"]))
    colour = (
        _TABLE_COLOURS[rng.integers(len(_TABLE_COLOURS))] if nuisance > 0 else _TABLE_COLOURS[0]
    )
    light = np.array([jit["light_x"], 1.0, -0.4])
    _draw_table(
        draw,
        corners_px,
        corners,
        camera.position,
        _jitter_colour(rng, colour, nuisance * 0.5),
        light / np.linalg.norm(light),
    )

    image = canvas.resize((IMAGE_WIDTH, IMAGE_HEIGHT), Image.Resampling.BOX)
    if jit["blur"] > 0.05:
        image = image.filter(ImageFilter.GaussianBlur(jit["blur"]))
    pixels = np.asarray(image, dtype=np.float32)
    cast = 1.0 + rng.uniform(-0.08, 0.08, size=3) * nuisance
    pixels = (pixels - 128.0) * jit["contrast"] + 128.0
    pixels = pixels * jit["brightness"] * cast
    if jit["noise"] > 0:
        pixels = pixels + rng.normal(0.0, jit["noise"], size=pixels.shape)
    return np.clip(pixels, 0, 255).astype(np.uint8)


# --- banks -------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=8)
def render_bank(
    per_class: int, seed: int = 0, split: str = "train", nuisance: float = 1.0
) -> ImageBank:
    """Render ``per_class`` images of each state; cached, since the same bank is reused a lot.

    Image ``i`` of state ``s`` is drawn from ``default_rng([seed, split_id, s, i])``: the bank
    is fixed by ``(seed, split)``, and the train and test splits of one seed never coincide.
    The returned arrays are read-only because the bank is shared between callers.
    """
    if split not in _SPLIT_IDS:
        raise UserError(f"unknown split {split!r}; use 'train' or 'test'")
    if per_class < 1:
        raise UserError(f"per_class must be at least 1, got {per_class}")
    images = np.empty((per_class * len(STATES), *IMAGE_SHAPE), dtype=np.uint8)
    labels = np.repeat(np.arange(len(STATES), dtype=np.int64), per_class)
    for position, state_index in enumerate(labels):
        rng = np.random.default_rng([seed, _SPLIT_IDS[split], int(state_index), position])
        images[position] = render_table_image(int(state_index), rng, nuisance)
    images.setflags(write=False)
    labels.setflags(write=False)
    return ImageBank(images, labels)


def render_split(
    train_per_class: int = 200, test_per_class: int = 100, seed: int = 0, nuisance: float = 1.0
) -> TableImages:
    """A rendered train/test split, fixed by ``seed``."""
    return TableImages(
        train=render_bank(train_per_class, seed, "train", nuisance),
        test=render_bank(test_per_class, seed, "test", nuisance),
    )


def load_image_folder(root: str | Path) -> ImageBank:
    """Load real images from ``root/<state>/*.{png,jpg,jpeg,bmp}``, resized to 128 x 170 RGB.

    Sub-folder names are the states of :data:`STATES` (case-insensitive); every state needs at
    least one image. Files are read in sorted order so the bank is reproducible.
    """
    root = Path(root)
    if not root.is_dir():
        raise UserError(f"image folder {root} does not exist; make one sub-folder per state")
    folders = {path.name.lower(): path for path in root.iterdir() if path.is_dir()}
    missing = [name for name in STATES if name not in folders]
    if missing:
        raise UserError(
            f"image folder {root} lacks sub-folders {missing}; it needs one per state: {STATES}"
        )
    images, labels = [], []
    for state_index, name in enumerate(STATES):
        files = sorted(p for p in folders[name].iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise UserError(f"{folders[name]} holds no image ({', '.join(IMAGE_SUFFIXES)})")
        for path in files:
            with Image.open(path) as image:
                resized = image.convert("RGB").resize(
                    (IMAGE_WIDTH, IMAGE_HEIGHT), Image.Resampling.BILINEAR
                )
            images.append(np.asarray(resized, dtype=np.uint8))
            labels.append(state_index)
    return ImageBank(np.stack(images), np.asarray(labels, dtype=np.int64))


def split_bank(bank: ImageBank, test_fraction: float = 0.3, seed: int = 0) -> TableImages:
    """A stratified train/test split of a bank, fixed by ``seed``; each state keeps >= 1 each."""
    if not 0.0 < test_fraction < 1.0:
        raise UserError(f"test_fraction must lie strictly between 0 and 1, got {test_fraction}")
    rng = np.random.default_rng(seed)
    train_idx, test_idx = [], []
    for state_index in range(len(STATES)):
        idx = rng.permutation(bank.indices_of(state_index))
        if len(idx) < 2:
            raise UserError(
                f"state {STATES[state_index]!r} has {len(idx)} image(s); a split needs at least 2"
            )
        n_test = min(max(1, round(len(idx) * test_fraction)), len(idx) - 1)
        test_idx.extend(idx[:n_test])
        train_idx.extend(idx[n_test:])
    train, test = np.sort(train_idx), np.sort(test_idx)
    return TableImages(
        train=ImageBank(bank.images[train], bank.labels[train]),
        test=ImageBank(bank.images[test], bank.labels[test]),
    )


# --- writing samples ---------------------------------------------------------------------------


def write_image_folder(bank: ImageBank, out_dir: str | Path) -> list[Path]:
    """Write a bank as ``out_dir/<state>/<state>_<k>.png`` (the layout :func:`load_image_folder`
    reads); returns the written paths."""
    out_dir = Path(out_dir)
    written = []
    for state_index, name in enumerate(STATES):
        folder = out_dir / name
        folder.mkdir(parents=True, exist_ok=True)
        for k, position in enumerate(bank.indices_of(state_index)):
            path = folder / f"{name}_{k:04d}.png"
            Image.fromarray(bank.images[position]).save(path)
            written.append(path)
    return written


def contact_sheet(bank: ImageBank, per_class: int = 6) -> Image.Image:
    """A grid image: one row per state (labelled), ``per_class`` images per row."""
    label_width, gap = 70, 2
    columns = max(1, per_class)
    sheet = Image.new(
        "RGB",
        (label_width + columns * (IMAGE_WIDTH + gap), len(STATES) * (IMAGE_HEIGHT + gap)),
        "white",
    )
    draw = ImageDraw.Draw(sheet)
    for row, name in enumerate(STATES):
        top = row * (IMAGE_HEIGHT + gap)
        draw.text((4, top + IMAGE_HEIGHT // 2 - 12), f"{name}\nd={state_level(row):+d}", "black")
        for col, position in enumerate(bank.indices_of(row)[:columns]):
            tile = Image.fromarray(bank.images[position])
            sheet.paste(tile, (label_width + col * (IMAGE_WIDTH + gap), top))
    return sheet
