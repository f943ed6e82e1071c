"""The course's recorded Spinbot dataset, shipped with the package (see README.md here)."""

from __future__ import annotations

from pathlib import Path

COURSE_FILE = "spinbotdata.txt"
COURSE_MD5 = "662dd568e263737619e03bac69f71c4d"
COURSE_SHA256 = "fb7fa3b065b0a639d458fd1bf75d3a06af7879173d5c7f9b9fb9df47ca0ba8a6"


def course_data_path() -> Path:
    """Path of the course's dataset (12 x 100, homework layout, 500 Hz)."""
    return Path(__file__).resolve().parent / COURSE_FILE


def load_course_data():
    """The course's dataset as a :class:`spinbot.dataset.Dataset`."""
    from spinbot.dataset import read

    return read(course_data_path())
