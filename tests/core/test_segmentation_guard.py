"""Issue 24's segmentation family: a hostile label map is one line naming the file, never an abort.

The attacks: a header declaring 10^15 voxels (VTK and pynrrd allocated on its word and aborted),
gzip data that inflates to 50 MB under a header of 1,000 voxels (a bomb), Slicer segment fields
that are not numbers, a FIFO.
"""

from __future__ import annotations

import gzip
import os
import struct

import numpy as np
import pytest

from musclegui.core.errors import InputError
from musclegui.core.io.segmentation import read_label_map

nrrd = pytest.importorskip("nrrd")


def _nrrd_header(sizes, encoding="raw", extra=""):
    return (f"NRRD0004\ntype: uint8\ndimension: {len(sizes)}\nspace: left-posterior-superior\n"
            f"sizes: {' '.join(map(str, sizes))}\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n"
            f"encoding: {encoding}\nspace origin: (0,0,0)\n{extra}\n").encode()


def test_a_nrrd_declaring_a_petabyte_is_refused_from_its_header(tmp_path):
    path = tmp_path / "huge.nrrd"
    path.write_bytes(_nrrd_header([100_000, 100_000, 100_000]) + b"\0" * 1000)
    with pytest.raises(InputError, match=r"declares 100000 x 100000 x 100000 voxels"):
        read_label_map(path)


def test_a_gzip_bomb_is_refused_as_it_inflates(tmp_path):
    path = tmp_path / "bomb.nrrd"
    path.write_bytes(_nrrd_header([10, 10, 10], "gzip") + gzip.compress(b"\0" * 50_000_000, 9))
    assert path.stat().st_size < 200_000
    with pytest.raises(InputError, match="inflates past the 1,000 bytes its header declares"):
        read_label_map(path)


def test_a_good_gzip_nrrd_still_reads(tmp_path):
    labels = np.zeros((10, 10, 10), np.uint8)
    labels[3:7, 3:7, 3:7] = 2
    nrrd.write(str(tmp_path / "ok.nrrd"), labels, {"encoding": "gzip", "space": "left-posterior-superior",
                                                   "space directions": np.eye(3), "space origin": np.zeros(3)})
    assert np.array_equal(read_label_map(tmp_path / "ok.nrrd").labels, labels)


@pytest.mark.parametrize("value", ["abc", "1e999", "9" * 5000, "-3"])
def test_segment_fields_that_are_not_numbers_name_the_field(tmp_path, value):
    labels = np.zeros((6, 6, 6), np.uint8)
    labels[2:4, 2:4, 2:4] = 1
    path = tmp_path / "m.seg.nrrd"
    nrrd.write(str(path), labels, {"space": "left-posterior-superior", "space directions": np.eye(3),
                                   "space origin": np.zeros(3), "Segment0_ID": "muscle", "Segment0_Name": "m",
                                   "Segment0_LabelValue": value})
    with pytest.raises(InputError, match="Segment0_LabelValue") as info:
        read_label_map(path)
    assert str(info.value).startswith(str(path))


def _nifti(path, dims, bitpix=8):
    head = bytearray(348)
    struct.pack_into("<i", head, 0, 348)
    struct.pack_into("<8h", head, 40, len(dims), *dims, *([1] * (7 - len(dims))))
    struct.pack_into("<hh", head, 70, 2, bitpix)
    struct.pack_into("<f", head, 108, 352.0)
    head[344:348] = b"n+1\0"
    path.write_bytes(bytes(head) + b"\0" * 4 + b"\0" * 64)


def test_a_nifti_declaring_a_trillion_voxels_is_refused_from_its_header(tmp_path):
    _nifti(tmp_path / "huge.nii", [30000, 30000, 30000])
    with pytest.raises(InputError, match=r"declares 30000 x 30000 x 30000 voxels"):
        read_label_map(tmp_path / "huge.nii")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs are POSIX")
def test_a_fifo_label_map_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "m.nrrd")
    with pytest.raises(InputError, match="not a regular file"):
        read_label_map(tmp_path / "m.nrrd")
