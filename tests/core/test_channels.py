"""Channels in core: each format's channels read with the names, colors and windows its
writer gave them (tifffile's OME and ImageJ writers, zarr with OMERO metadata, SimpleITK's
vector MetaImage, pynrrd's vector and RGB kinds, nibabel's RGB24 and vector NIfTI); the
mixture of two media against the emission-absorption integral (NumPy reference caster on a
slab); the color node's sRGB decoding against colour-science; channels through resampling
and the voxel budget."""
import math

import colour
import nibabel as nib
import nrrd
import numpy as np
import pytest
import SimpleITK as sitk
import tifffile
import zarr

from volumina.core import transfer_tree as tt
from volumina.core.camera import Camera
from volumina.core.channels import (
    Channel,
    channel_component,
    color_from_int,
    color_from_wavelength,
    default_color,
    mixture_tree,
    to_linear,
)
from volumina.core.errors import ParameterError
from volumina.core.io import read_volume
from volumina.core.raycast import render
from volumina.core.resample import fit_to_budget
from volumina.core.volume import Volume


def stack(seed=0, shape=(3, 6, 10, 12)):
    return np.random.default_rng(seed).integers(0, 4000, shape).astype(np.uint16)


def test_ome_tiff_channels_keep_their_names_colors_and_wavelength_colors(tmp_path):
    data = stack()                                                  # (c, z, y, x)
    colors = [-16776961, None, None]                                # 0xFF0000FF: red, opaque
    xml = ('<?xml version="1.0"?><OME xmlns="http://www.openmicroscopy.org/Schemas/OME/2016-06"><Image ID="Image:0">'
           '<Pixels ID="Pixels:0" DimensionOrder="XYCZT" Type="uint16" SizeX="12" SizeY="10" SizeZ="6" SizeC="3" '
           'SizeT="1" PhysicalSizeX="0.5" PhysicalSizeY="0.5" PhysicalSizeZ="1.0">'
           f'<Channel ID="Channel:0:0" Name="mito" Color="{colors[0]}" SamplesPerPixel="1"/>'
           '<Channel ID="Channel:0:1" Name="GFP" SamplesPerPixel="1"/>'
           '<Channel ID="Channel:0:2" Name="far" EmissionWavelength="650" SamplesPerPixel="1"/>'
           '<TiffData/></Pixels></Image></OME>')
    tifffile.imwrite(tmp_path / "c.ome.tif", np.moveaxis(data, 0, 1), photometric="minisblack", description=xml,
                     metadata=None)
    vol = read_volume(str(tmp_path / "c.ome.tif"))
    assert [c.name for c in vol.channels] == ["mito", "GFP", "far"]
    for k in range(3):
        assert np.array_equal(vol.channels[k].data, data[k])
    assert vol.channels[0].color == pytest.approx((1.0, 0.0, 0.0))
    assert vol.channels[1].color is None and default_color("GFP", 1, 3) == (0.0, 1.0, 0.0)
    r, g, b = vol.channels[2].color                                # 650 nm: red
    assert r == pytest.approx(1.0) and g < 0.5 and b < 0.2
    assert np.allclose(vol.spacing, (1e-3, 0.5e-3, 0.5e-3))


def test_imagej_hyperstack_channels_take_their_luts_and_ranges(tmp_path):
    data = stack(1)
    luts = [np.zeros((3, 256), np.uint8) for _ in range(3)]
    for k, lut in enumerate(luts):
        lut[k] = np.arange(256)                                    # red, green, blue ramps
    tifffile.imwrite(tmp_path / "h.tif", np.moveaxis(data, 0, 1), imagej=True,
                     metadata={"axes": "ZCYX", "LUTs": luts, "Ranges": (0, 1000, 10, 2000, 20, 3000)})
    vol = read_volume(str(tmp_path / "h.tif"))
    assert [c.color for c in vol.channels] == [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
    assert [c.window for c in vol.channels] == [(0, 1000), (10, 2000), (20, 3000)]
    assert np.array_equal(vol.channels[2].data, data[2])


def test_ome_zarr_channels_come_with_their_omero_labels_colors_and_windows(tmp_path):
    data = stack(2)
    root = zarr.open_group(str(tmp_path / "i.zarr"), mode="w", zarr_format=2)
    root.create_array("0", data=data, chunks=data.shape)
    root.create_array("1", data=data[:, ::2, ::2, ::2], chunks=data[:, ::2, ::2, ::2].shape)
    root.attrs["multiscales"] = [{"version": "0.4", "axes": [{"name": "c", "type": "channel"}] + [
        {"name": a, "type": "space", "unit": "micrometer"} for a in "zyx"], "datasets": [
        {"path": str(k), "coordinateTransformations": [{"type": "scale", "scale": [1.0, *[2.0 ** k] * 3]}]}
        for k in range(2)]}]
    root.attrs["omero"] = {"channels": [{"label": "DAPI", "color": "0000FF", "window": {"start": 5, "end": 900}},
                                        {"label": "actin", "color": "FF00FF"}, {"label": "x", "color": "nothex"}]}
    vol = read_volume(str(tmp_path / "i.zarr"))
    assert [(c.name, c.color, c.window) for c in vol.channels] == [
        ("DAPI", (0.0, 0.0, 1.0), (5.0, 900.0)), ("actin", (1.0, 0.0, 1.0), None), ("x", None, None)]
    assert np.array_equal(vol.channels[1].data, data[1])
    small = read_volume(str(tmp_path / "i.zarr"), max_voxels=3 * 6 * 10 * 12 - 1)   # channels count in the budget
    assert small.shape == (3, 5, 6) and len(small.channels) == 3


def test_vector_metaimage_nrrd_and_nifti_read_as_channels_and_rgb_as_color(tmp_path):
    vec = stack(3, (6, 10, 12, 4)).astype(np.float32)
    sitk.WriteImage(sitk.GetImageFromArray(vec, isVector=True), str(tmp_path / "v.mha"))
    vol = read_volume(str(tmp_path / "v.mha"))
    assert len(vol.channels) == 4 and not vol.true_color
    assert np.array_equal(vol.channels[3].data, vec[..., 3])
    rgb = stack(4, (6, 10, 12, 3)).astype(np.uint8)
    sitk.WriteImage(sitk.GetImageFromArray(rgb, isVector=True), str(tmp_path / "rgb.mha"))
    vol = read_volume(str(tmp_path / "rgb.mha"))
    assert vol.true_color and np.array_equal(vol.channels[1].data, rgb[..., 1])
    nrrd.write(str(tmp_path / "v.nrrd"), np.moveaxis(vec, -1, 0),           # (kinds: fastest axis first)
               {"kinds": ["domain", "domain", "domain", "vector"]}, index_order="C")
    vol = read_volume(str(tmp_path / "v.nrrd"))
    assert len(vol.channels) == 4 and np.array_equal(vol.channels[2].data, vec[..., 2])
    structured = np.zeros((12, 10, 6), dtype=[("R", "u1"), ("G", "u1"), ("B", "u1")])
    structured["G"] = np.transpose(rgb[..., 1], (2, 1, 0))
    nib.save(nib.Nifti1Image(structured, np.eye(4)), str(tmp_path / "rgb.nii"))
    vol = read_volume(str(tmp_path / "rgb.nii"))
    assert vol.true_color and np.array_equal(vol.channels[1].data, rgb[..., 1])
    vector = np.transpose(vec, (2, 1, 0, 3))[:, :, :, None, :]
    img = nib.Nifti1Image(vector, np.eye(4))
    img.header.set_intent("vector")
    nib.save(img, str(tmp_path / "v.nii"))
    vol = read_volume(str(tmp_path / "v.nii"))
    assert len(vol.channels) == 4 and np.array_equal(vol.channels[3].data, vec[..., 3])


def test_a_mixture_of_two_media_is_the_ea_integral_of_their_summed_extinction():
    """A slab of two overlapping channels, cast by the NumPy reference: the emission-only
    integral of the summed medium, color sum sigma_i c_i / sum sigma_i, opacity 1 - exp(-sum L)."""
    depth, alphas, colors = 6, (0.08, 0.15), ((1.0, 0.1, 0.1), (0.1, 0.3, 1.0))
    data = np.zeros((depth + 4, 12, 12), np.float32)
    data[2:-2] = 1.0
    chans = [Channel("a", data, colors[0], (0.49, 0.51)), Channel("b", data.copy(), colors[1], (0.49, 0.51))]
    vol = Volume(data, channels=chans)
    tree = mixture_tree([{"color": c, "window": (0.49, 0.51), "opacity": a} for c, a in zip(colors, alphas)])
    cam = Camera.look_at((5.5, 5.5, 200.0), (5.5, 5.5, 0.0), up=(0, 1, 0), scale_mm=4.0)
    img = render(vol, cam, 8, 8, tree=tree, model="emission-absorption", step_voxels=0.05).image
    sigma = [-math.log(1 - a) for a in alphas]
    mix = sum(s * np.array(to_linear(c)) for s, c in zip(sigma, colors)) / sum(sigma)
    want = mix * (1 - math.exp(-sum(sigma) * depth))
    assert np.abs(img[2:6, 2:6, :3].reshape(-1, 3).mean(axis=0) - want).max() < 2e-3
    # the sum of opacities (Eq. 3.10) saturates instead: the mixture is not it
    c_sum, a_sum = tt.evaluate({"type": "sum", "inputs": tree["inputs"]}, {"channel:1": data, "channel:2": data})
    c_mix, a_mix = tt.evaluate(tree, {"channel:1": data, "channel:2": data})
    assert a_mix[5, 5, 5] == pytest.approx(1 - (1 - alphas[0]) * (1 - alphas[1]), rel=1e-5)
    assert a_sum[5, 5, 5] == pytest.approx(sum(alphas), rel=1e-5)


def test_a_color_node_decodes_srgb_as_colour_science_does():
    values = np.linspace(0, 255, 52, dtype=np.float32)
    node = {"type": "color", "fields": ["channel:1", "channel:2", "channel:3"], "range": [0, 255], "srgb": True,
            "opacity": {"type": "field", "field": "scalar"}}
    color, _ = tt.evaluate(node, {"channel:1": values, "channel:2": values[::-1], "channel:3": values,
                                  "scalar": values / 255})
    want = colour.cctf_decoding(values / 255.0, "sRGB")
    assert np.allclose(color[:, 0], want, atol=1e-5) and np.allclose(color[:, 1], want[::-1], atol=1e-5)
    with pytest.raises(ParameterError, match="range"):
        tt.validate({**node, "range": [5, 5]})


def test_channel_colors_from_files_and_the_components_they_make():
    assert color_from_int(16711935) == pytest.approx((0.0, 1.0, 0.0))           # 0x00FF00FF
    assert color_from_int(-16776961) == pytest.approx((1.0, 0.0, 0.0))          # 0xFF0000FF (signed)
    assert color_from_wavelength(460)[2] == pytest.approx(1.0)                     # blue light
    comp = channel_component(1, (0.0, 1.0, 0.0), (100, 200), 0.3)
    assert comp["field"] == "channel:2" and comp["tf"]["opacity_points"] == [[100.0, 0.0], [200.0, 0.3]]
    assert tt.fields_used(mixture_tree([{"color": (1, 0, 0), "window": (0, 1)}] * 2)) == {"channel:1", "channel:2"}


def test_channels_are_resampled_with_the_study_and_the_first_shares_its_array():
    data = stack(5, (8, 16, 16))
    other = stack(6, (8, 16, 16))
    vol = Volume(data, channels=[Channel("a", data), Channel("b", other)])
    small = fit_to_budget(vol, 4 * 8 * 8)
    assert small.shape == (4, 8, 8) and small.channels[0].data is small.data
    assert np.allclose(small.channels[1].data.mean(), other.mean(), rtol=0.05)
    with pytest.raises(Exception, match="channel 'b'"):
        Volume(data, channels=[Channel("b", other[:4])])
