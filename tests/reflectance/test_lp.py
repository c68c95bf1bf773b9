"""An image stack and its light directions (.lp), fitted to the PTM biquadratic: exact
biquadratics come back, a Lambertian relief gives the least-squares fit computed here, and
broken stacks are refused with one line."""

import numpy as np
import pytest
from PIL import Image

from substrate.errors import ReflectanceCorrupt, ReflectanceError
from substrate.reflectance import fit_lp, read_lp, read_reflectance


def _write_stack(folder, images, dirs, *, bits=16, count_line=True, names=None):
    """PNG images and an .lp file naming them, written here."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = [str(len(images))] if count_line else []
    for i, (img, d) in enumerate(zip(images, dirs, strict=True)):
        name = names[i] if names else f"img_{i:03d}.png"
        if bits == 16:
            a = np.clip(np.rint(img * 65535), 0, 65535).astype(np.uint16)
            Image.fromarray(a).save(folder / name)
        else:
            Image.fromarray(np.clip(np.rint(img * 255), 0, 255).astype(np.uint8)).save(
                folder / name)
        lines.append(f"{name} {d[0]:.9f} {d[1]:.9f} {d[2]:.9f}")
    (folder / "stack.lp").write_text("\n".join(lines) + "\n")
    return folder / "stack.lp"


def test_an_exact_biquadratic_comes_back(tmp_path, gen):
    h, w = 20, 24
    rng = np.random.default_rng(3)
    # coefficients keeping r in (0.1, 0.9) for every light of the dome
    coef = np.zeros((h, w, 6))
    coef[..., 5] = rng.uniform(0.4, 0.6, (h, w))
    coef[..., 3:5] = rng.uniform(-0.12, 0.12, (h, w, 2))
    coef[..., 0:3] = rng.uniform(-0.08, 0.08, (h, w, 3))
    dirs = gen.light_dirs()
    u, v = dirs[:, 0], dirs[:, 1]
    b = np.stack([u * u, v * v, u * v, u, v, np.ones_like(u)], axis=1)
    images = np.einsum("hwk,nk->nhw", coef, b)
    assert images.min() > 0 and images.max() < 1
    rmap = fit_lp(_write_stack(tmp_path, images, dirs))
    assert rmap.source["images"] == len(dirs)
    assert np.abs(rmap.coefficients - coef).max() < 2e-4  # 16-bit images
    assert np.allclose(rmap.light_dirs, dirs, atol=1e-8)


def test_a_lambertian_relief_gives_the_least_squares_fit(tmp_path, gen):
    n, albedo = gen.relief(36, 48)
    dirs = gen.light_dirs(rings=(20, 45, 65), per_ring=8)
    images = gen.lambert(n, albedo, dirs)
    lp = _write_stack(tmp_path, images, dirs, bits=8, count_line=False)
    rmap = read_reflectance(lp)
    q = np.stack([np.asarray(Image.open(tmp_path / f"img_{i:03d}.png"), float) / 255
                  for i in range(len(dirs))])
    want = gen.lstsq_fit(q, dirs)
    assert np.abs(rmap.coefficients - want).max() < 1e-9
    # the fit reproduces the images to within the Lambertian's departure from a biquadratic
    assert rmap.source["fit_rms"] == pytest.approx(
        np.sqrt(np.mean((np.einsum("hwk,nk->nhw", want, np.stack(
            [dirs[:, 0] ** 2, dirs[:, 1] ** 2, dirs[:, 0] * dirs[:, 1], dirs[:, 0], dirs[:, 1],
             np.ones(len(dirs))], axis=1)) - q) ** 2)), rel=1e-9)


def test_names_with_spaces_comments_and_unnormalised_vectors(tmp_path, gen):
    dirs = gen.light_dirs(rings=(30, 60), per_ring=4)
    images = np.full((len(dirs), 4, 5), 0.5)
    names = [f"shot {i}.png" for i in range(len(dirs))]
    lp = _write_stack(tmp_path, images, dirs * 3.0, names=names)
    text = lp.read_text().splitlines()
    lp.write_text("\n".join([text[0], "# a comment", ""] + text[1:]) + "\n")
    entries = read_lp(lp)
    assert [p.name for p, _ in entries] == names
    assert np.allclose([d for _, d in entries], dirs, atol=1e-8)
    assert np.abs(fit_lp(lp).coefficients - [0, 0, 0, 0, 0, 0.5]).max() < 1e-4


@pytest.mark.parametrize("edit,needle,cls", [
    (lambda t: t.replace("img_002.png 0", "img_002.png x"), "must be three numbers",
     ReflectanceCorrupt),
    (lambda t: t.replace("\n", "\nlonely\n", 1), "must be 'image lx ly lz'", ReflectanceCorrupt),
    (lambda t: "7\n" + "\n".join(t.splitlines()[1:]), "the first line says 7 images",
     ReflectanceCorrupt),
    (lambda t: "\n".join(t.splitlines()[1:6]), "the biquadratic fit needs at least 6",
     ReflectanceCorrupt),
    (lambda t: t.replace("img_003.png", "missing.png"), "not found", ReflectanceError),
])
def test_broken_lp_files_are_refused(tmp_path, gen, edit, needle, cls):
    dirs = gen.light_dirs(rings=(30, 60), per_ring=4)
    lp = _write_stack(tmp_path, np.full((len(dirs), 4, 5), 0.5), dirs)
    lp.write_text(edit(lp.read_text()))
    with pytest.raises(cls, match=needle):
        fit_lp(lp)


def test_lights_from_below_one_direction_or_mixed_sizes_are_refused(tmp_path, gen):
    dirs = gen.light_dirs(rings=(30, 60), per_ring=4)
    lp = _write_stack(tmp_path / "a", np.full((len(dirs), 4, 5), 0.5), dirs)
    lp.write_text(lp.read_text().replace(f"{dirs[3][2]:.9f}", f"{-dirs[3][2]:.9f}"))
    with pytest.raises(ReflectanceCorrupt, match="lz > 0"):
        read_lp(lp)
    same = np.repeat(dirs[:1], 8, axis=0)
    with pytest.raises(ReflectanceError, match="condition"):
        fit_lp(_write_stack(tmp_path / "b", np.full((8, 4, 5), 0.5), same))
    lp = _write_stack(tmp_path / "c", np.full((len(dirs), 4, 5), 0.5), dirs)
    Image.fromarray(np.zeros((3, 3), np.uint8)).save(tmp_path / "c" / "img_004.png")
    with pytest.raises(ReflectanceCorrupt, match="3 x 3 px, the first image"):
        fit_lp(lp)
    (tmp_path / "c" / "img_004.png").write_bytes(b"\x89PNG broken")
    with pytest.raises(ReflectanceCorrupt, match="cannot read the image"):
        fit_lp(lp)
