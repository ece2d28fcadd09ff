"""The solidify job options on POST /v1/jobs: accepted, stored in the job's parameters, and a
4xx JSON error for a bad value or an option without its method (no worker runs here)."""

from __future__ import annotations

import pytest

from tests.meshes import cube_stl

from .test_api import assert_error, post_stl


@pytest.mark.parametrize("query, expected", [
    ("?solidify=thicken&thickness=1.5", {"solidify": "thicken", "thickness": 1.5, "wrap_distance": None}),
    ("?solidify=wrap", {"solidify": "wrap", "thickness": None, "wrap_distance": None}),
    ("?solidify=wrap&wrap_distance=0.4&solidify_resolution=0.1",
     {"solidify": "wrap", "wrap_distance": 0.4, "solidify_resolution": 0.1}),
    ("", {"solidify": "none", "thickness": None, "wrap_distance": None}),
])
def test_submit_accepts_solidify_options(client, query, expected):
    r = post_stl(client, params=query)
    assert r.status_code == 202, r.text
    params = r.json()["options"]["params"]
    assert {k: params[k] for k in expected} == expected


@pytest.mark.parametrize("query, what", [
    ("?solidify=melt", "solidify"), ("?solidify=thicken&thickness=0", "thickness"),
    ("?solidify=thicken&thickness=-2", "thickness"), ("?solidify=thicken&thickness=5000", "thickness"),
    ("?solidify=wrap&wrap_distance=abc", "wrap_distance"), ("?thickness=1", "thickness"),
    ("?solidify=wrap&thickness=1", "thickness"), ("?solidify=thicken&wrap_distance=1", "wrap_distance"),
    ("?solidify=none&solidify_resolution=0.2", "solidify_resolution"),
])
def test_submit_bad_solidify_option_is_invalid_option(client, query, what):
    body = assert_error(post_stl(client, params=query), 422, "invalid_option")
    assert what in body["message"]


def test_submit_solidify_as_multipart_fields(client):
    r = client.post("/v1/jobs", files={"file": ("sheet.stl", cube_stl(), "model/stl")},
                    data={"solidify": "thicken", "thickness": "0.8"})
    assert r.status_code == 202, r.text
    assert r.json()["options"]["params"]["thickness"] == 0.8
    assert_error(client.post("/v1/jobs", files={"file": ("sheet.stl", cube_stl(), "model/stl")},
                             data={"thickness": "0.8"}), 422, "invalid_option")
