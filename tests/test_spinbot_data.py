"""The course's dataset shipped in spinbot/data: the file the README describes."""

import hashlib
import re
from pathlib import Path

import numpy as np

from spinbot import data


def test_course_file_has_the_readme_checksums():
    path = data.course_data_path()
    raw = path.read_bytes()
    readme = (Path(data.__file__).parent / "README.md").read_text()
    md5 = re.search(r"md5 `([0-9a-f]{32})`", readme).group(1)
    sha = re.search(r"sha256 `([0-9a-f]{64})`", readme).group(1)
    assert hashlib.md5(raw).hexdigest() == md5 == data.COURSE_MD5
    assert hashlib.sha256(raw).hexdigest() == sha == data.COURSE_SHA256
    size = int(re.search(r"Size: ([\d,]+) bytes", readme).group(1).replace(",", ""))
    assert len(raw) == size


def test_course_file_layout_matches_readme():
    arr = np.loadtxt(data.course_data_path())
    assert arr.shape == (12, 100)
    ds = data.load_course_data()
    assert len(ds) == 100
    np.testing.assert_array_equal(ds.q, arr[0:3].T)
    np.testing.assert_array_equal(ds.u, arr[9:12].T)
