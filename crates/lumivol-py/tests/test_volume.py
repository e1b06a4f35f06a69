"""Volumes from numpy and files: axis order against nibabel, the copy and the view, dtypes,
errors, pickling."""

import gc
import pickle

import numpy as np
import pytest

import lumivol
from conftest import blobs

nib = pytest.importorskip("nibabel")

SPACING = (0.8, 1.0, 1.5)
ORIGIN_RAS = (10.0, -20.0, 30.0)


def write_nifti(path, zyx):
    """Writes the [z, y, x] array as NIfTI with nibabel, whose arrays are indexed [x, y, z]."""
    affine = np.diag([*SPACING, 1.0])
    affine[:3, 3] = ORIGIN_RAS
    img = nib.Nifti1Image(zyx.T, affine)
    img.set_data_dtype(zyx.dtype)
    nib.save(img, str(path))
    return img


def test_axis_order_matches_nibabel(tmp_path, zyx):
    p = tmp_path / "blobs.nii.gz"
    write_nifti(p, zyx)
    vol = lumivol.open(p)
    # lumivol's x-fastest storage is numpy's C order of [z, y, x].
    assert vol.shape == zyx.shape and vol.dims == zyx.shape[::-1]
    assert vol.dtype == "i16"
    np.testing.assert_array_equal(vol.to_numpy(), zyx)
    # nibabel's own reading, indexed [x, y, z], is the transpose.
    np.testing.assert_array_equal(np.asanyarray(nib.load(str(p)).dataobj), vol.to_numpy().T)
    # RAS → LPS: x and y flip.
    assert vol.spacing == pytest.approx(SPACING)
    assert vol.origin == pytest.approx((-10.0, 20.0, 30.0))
    assert np.allclose(vol.direction, np.diag([-1.0, -1.0, 1.0]))
    same = lumivol.from_nibabel(nib.load(str(p)))
    assert same.spacing == pytest.approx(vol.spacing) and same.origin == pytest.approx(vol.origin)
    assert np.allclose(same.direction, vol.direction)
    np.testing.assert_array_equal(same.to_numpy(), vol.to_numpy())


def test_numpy_and_nifti_render_the_same_picture(tmp_path, zyx, tfd):
    p = tmp_path / "blobs.nii.gz"
    write_nifti(p, zyx)
    from_file = lumivol.open(p)
    from_array = lumivol.Volume(zyx, spacing=SPACING, origin=(-10.0, 20.0, 30.0),
                                direction=np.diag([-1.0, -1.0, 1.0]))
    a = lumivol.render(from_file, tf=tfd, size=(64, 48), backend="cpu")
    b = lumivol.render(from_array, tf=tfd, size=(64, 48), backend="cpu")
    assert a.shape == (48, 64, 4) and a.dtype == np.uint8
    assert a[..., :3].max() > 50, "the picture should show the blobs"
    assert np.abs(a.astype(np.float64) - b.astype(np.float64)).max() <= 1e-6
    # A transposed reading is a different picture: the comparison can fail.
    c = lumivol.render(lumivol.Volume(np.ascontiguousarray(zyx.transpose(2, 1, 0))), tf=tfd,
                       size=(64, 48), backend="cpu")
    assert np.abs(a.astype(int) - c.astype(int)).max() > 10


def test_a_c_ordered_array_is_shared_not_copied(zyx):
    vol = lumivol.Volume(zyx)
    assert vol.is_shared
    view = vol.to_numpy()
    assert np.shares_memory(view, zyx), "the volume's voxels are the array's memory"
    assert view.__array_interface__["data"][0] == zyx.__array_interface__["data"][0]
    assert not view.flags.writeable and zyx.flags.writeable
    with pytest.raises(ValueError):
        view[0, 0, 0] = 1
    # The volume keeps the array alive, and the view keeps the volume alive.
    expected = zyx.copy()
    del vol
    gc.collect()
    np.testing.assert_array_equal(view, expected)
    v2 = lumivol.Volume(np.ascontiguousarray(expected))
    ref = v2.to_numpy()
    del v2
    gc.collect()
    np.testing.assert_array_equal(ref, expected)


def test_other_layouts_and_copy_true_are_copied_once(zyx):
    # Fortran order and strided views are read in [z, y, x] index order, into a copy.
    f = np.asfortranarray(zyx)
    vf = lumivol.Volume(f)
    assert not vf.is_shared and not np.shares_memory(vf.to_numpy(), f)
    np.testing.assert_array_equal(vf.to_numpy(), zyx)
    strided = blobs((40, 24, 28))[::2]
    vs = lumivol.Volume(strided)
    assert not vs.is_shared
    np.testing.assert_array_equal(vs.to_numpy(), strided)
    src = zyx.copy()
    vc = lumivol.Volume(src, copy=True)
    assert not vc.is_shared and not np.shares_memory(vc.to_numpy(), src)
    src[:] = 0
    np.testing.assert_array_equal(vc.to_numpy(), zyx)
    # A read-only array is shared too (lumivol only reads).
    ro = zyx.copy()
    ro.flags.writeable = False
    assert lumivol.Volume(ro).is_shared


@pytest.mark.parametrize("dtype,name", [(np.uint8, "u8"), (np.int8, "i8"), (np.uint16, "u16"),
                                        (np.int16, "i16"), (np.uint32, "u32"), (np.int32, "i32"),
                                        (np.float32, "f32"), (np.float64, "f64")])
def test_every_voxel_type_stays_in_its_type(dtype, name):
    a = (np.arange(4 * 5 * 6) % 100).reshape(4, 5, 6).astype(dtype)
    vol = lumivol.Volume(a)
    assert vol.dtype == name and vol.to_numpy().dtype == dtype
    np.testing.assert_array_equal(vol.to_numpy(), a)
    assert vol.value_range == (0.0, 99.0)


@pytest.mark.parametrize("bad,msg", [
    (np.zeros((4, 4, 4), np.int64), "unsupported dtype <i8"),
    (np.zeros((4, 4, 4), np.float16), "unsupported dtype"),
    (np.zeros((4, 4, 4), bool), "unsupported dtype"),
    (np.zeros((4, 4, 4), ">u2"), "unsupported dtype >u2"),
    (np.zeros((4, 4), np.uint8), "expected a 3-D array indexed [z, y, x], got shape [4, 4]"),
    ([[[1, 2]]], "expected a numpy array"),
])
def test_unsupported_arrays_give_clear_errors(bad, msg):
    with pytest.raises(ValueError) as e:
        lumivol.Volume(bad)
    assert msg in str(e.value)


def test_bad_geometry_and_values_raise_value_error(zyx):
    with pytest.raises(ValueError, match="spacing: expected 3 numbers, got 2"):
        lumivol.Volume(zyx, spacing=(1, 2))
    with pytest.raises(ValueError, match="spacing"):
        lumivol.Volume(zyx, spacing=(1, -1, 1))
    with pytest.raises(ValueError, match="direction matrix is singular"):
        lumivol.Volume(zyx, direction=np.zeros((3, 3)))
    f = zyx.astype(np.float32)
    f[1, 2, 3] = np.nan
    with pytest.raises(ValueError, match="1 voxels are NaN or infinite"):
        lumivol.Volume(f)
    with pytest.raises(ValueError, match="rescale"):
        lumivol.Volume(zyx, rescale=(0.0, 1.0))


def test_files_that_cannot_be_read_raise_os_error(tmp_path):
    missing = tmp_path / "missing.nii"
    with pytest.raises(FileNotFoundError) as e:
        lumivol.open(missing)
    assert str(missing) in str(e.value)
    junk = tmp_path / "junk.nii"
    junk.write_bytes(b"not a nifti file at all")
    with pytest.raises(OSError) as e:
        lumivol.open(junk)
    assert "junk.nii" in str(e.value)
    unknown = tmp_path / "notes.txt"
    unknown.write_text("hello")
    with pytest.raises(OSError, match="unknown volume format"):
        lumivol.open(unknown)
    with pytest.raises(ValueError, match="unknown built-in volume \"teapot\""):
        lumivol.builtin("teapot")


def test_volumes_pickle_by_array_path_and_name(tmp_path, zyx):
    arr = lumivol.Volume(zyx, spacing=SPACING, origin=(1, 2, 3), rescale=(2.0, -5.0), name="blobs")
    back = pickle.loads(pickle.dumps(arr))
    np.testing.assert_array_equal(back.to_numpy(), zyx)
    assert (back.spacing, back.origin, back.rescale, back.name) == (arr.spacing, arr.origin, arr.rescale, "blobs")
    p = tmp_path / "b.nii.gz"
    write_nifti(p, zyx)
    by_path = pickle.dumps(lumivol.open(p))
    assert len(by_path) < 500, "a file's volume pickles by path, not by voxels"
    np.testing.assert_array_equal(pickle.loads(by_path).to_numpy(), zyx)
    b = pickle.loads(pickle.dumps(lumivol.builtin("ao-scene", 24)))
    assert b.builtin == ("ao-scene", 24) and b.shape == (24, 24, 24)


@pytest.mark.parametrize("ext", [".nrrd", ".nii.gz", ".mha"])
def test_axis_order_matches_simpleitk(tmp_path, zyx, tfd, ext):
    sitk = pytest.importorskip("SimpleITK")
    # SimpleITK's arrays are indexed [z, y, x] like lumivol's, its geometry is LPS along x, y, z.
    img = sitk.GetImageFromArray(zyx)
    img.SetSpacing((0.8, 1.0, 1.5))
    img.SetOrigin((5.0, -7.0, 12.0))
    direction = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # x → +y, y → −x
    img.SetDirection(direction.ravel().tolist())
    p = tmp_path / f"blobs{ext}"
    sitk.WriteImage(img, str(p))
    vol = lumivol.open(p)
    np.testing.assert_array_equal(vol.to_numpy(), zyx)
    assert vol.spacing == pytest.approx(img.GetSpacing())
    assert vol.origin == pytest.approx(img.GetOrigin())
    assert np.allclose(vol.direction, np.reshape(img.GetDirection(), (3, 3)))
    # The same arguments give lumivol.Volume the same volume and picture.
    back = sitk.ReadImage(str(p))
    same = lumivol.Volume(sitk.GetArrayFromImage(back), spacing=back.GetSpacing(), origin=back.GetOrigin(),
                          direction=np.reshape(back.GetDirection(), (3, 3)))
    np.testing.assert_array_equal(lumivol.render(same, tf=tfd, size=(48, 40), backend="cpu"),
                                  lumivol.render(vol, tf=tfd, size=(48, 40), backend="cpu"))
