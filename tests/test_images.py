"""Table images: shape, determinism, the split, the tilt cue, and loading real images."""

import numpy as np
import pytest
from PIL import Image

from voicereward.errors import UserError
from voicereward.rl.images import (
    IMAGE_SHAPE,
    STATES,
    SceneConfig,
    contact_sheet,
    load_image_folder,
    render_bank,
    render_split,
    render_table_image,
    split_bank,
    table_corners,
    write_image_folder,
)


def test_rendered_images_are_128_by_170_rgb_uint8():
    bank = render_bank(2, seed=0)
    assert bank.images.shape == (2 * len(STATES), *IMAGE_SHAPE)
    assert IMAGE_SHAPE == (128, 170, 3)
    assert bank.images.dtype == np.uint8
    assert bank.counts() == {name: 2 for name in STATES}


def test_rendering_is_fixed_by_seed_and_train_differs_from_test():
    first = render_bank.__wrapped__(2, seed=3, split="train")
    again = render_bank.__wrapped__(2, seed=3, split="train")
    np.testing.assert_array_equal(first.images, again.images)
    other_seed = render_bank.__wrapped__(2, seed=4, split="train")
    test = render_bank.__wrapped__(2, seed=3, split="test")
    assert not np.array_equal(first.images, other_seed.images)
    assert not np.array_equal(first.images, test.images)


def test_far_end_rises_with_the_state_level():
    scene = SceneConfig()
    far_top_heights = [table_corners(level, scene)[4, 1] for level in (-2, -1, 0, 1, 2)]
    assert np.all(np.diff(far_top_heights) > 0)
    np.testing.assert_allclose(far_top_heights[4], 2 * scene.level_cm)
    np.testing.assert_allclose(table_corners(0, scene)[[0, 4], 1], [0.0, 0.0])


def test_clean_images_of_different_states_differ_and_nuisance_varies_images():
    clean = [render_table_image(s, np.random.default_rng(0), nuisance=0.0) for s in range(5)]
    for a in range(5):
        for b in range(a + 1, 5):
            assert np.abs(clean[a].astype(int) - clean[b].astype(int)).sum() > 0
    rng = np.random.default_rng(0)
    noisy = [render_table_image(2, rng, nuisance=1.0) for _ in range(2)]
    assert not np.array_equal(noisy[0], noisy[1])
    # With no nuisance every image of a state is the same canonical view.
    again = render_table_image(2, np.random.default_rng(9), nuisance=0.0)
    np.testing.assert_array_equal(clean[2], again)


def test_folder_round_trip_and_stratified_split(tmp_path):
    bank = render_bank(4, seed=1)
    write_image_folder(bank, tmp_path)
    # A real user's image of another size is resized.
    Image.new("RGB", (340, 256), "red").save(tmp_path / "keep" / "extra.jpg")
    loaded = load_image_folder(tmp_path)
    assert loaded.counts() == {"downdown": 4, "down": 4, "keep": 5, "up": 4, "upup": 4}
    assert loaded.images.shape[1:] == IMAGE_SHAPE
    np.testing.assert_array_equal(loaded.images[:4], bank.images[:4])  # PNG is lossless

    split = split_bank(loaded, test_fraction=0.25, seed=0)
    assert split.test.counts() == {name: 1 for name in STATES}
    assert len(split.train) + len(split.test) == len(loaded)
    again = split_bank(loaded, test_fraction=0.25, seed=0)
    np.testing.assert_array_equal(split.test.images, again.test.images)


def test_folder_without_every_state_is_a_user_error(tmp_path):
    (tmp_path / "up").mkdir()
    with pytest.raises(UserError, match="lacks sub-folders"):
        load_image_folder(tmp_path)
    with pytest.raises(UserError, match="does not exist"):
        load_image_folder(tmp_path / "missing")


def test_contact_sheet_has_a_row_per_state():
    sheet = contact_sheet(render_split(2, 1, seed=0).train, per_class=2)
    width, height = sheet.size
    assert height >= len(STATES) * IMAGE_SHAPE[0]
    assert width >= 2 * IMAGE_SHAPE[1]


def test_cli_images_writes_a_loadable_sample_set_and_contact_sheet(tmp_path):
    from click.testing import CliRunner

    from voicereward.cli import main

    result = CliRunner().invoke(main, ["images", "--out", str(tmp_path), "--per-class", "2"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "contact_sheet.png").is_file()
    assert load_image_folder(tmp_path).counts() == {name: 2 for name in STATES}
