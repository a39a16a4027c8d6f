"""The fuzzer of tests/fuzzer.py on a few hundred seeded cases (``python bench/fuzz.py --cases N``
runs as many as asked): none may end in a traceback, a NaN or Inf in an image, a hang or a
runaway process."""

import pytest

import fuzzer

CASES = range(300)


def test_fuzzed_scenes_end_in_a_clean_error_or_a_finite_image(tmp_path):
    result = fuzzer.run_cases(CASES, str(tmp_path), timeout=120)
    assert result["defects"] == [], result["defects"][:3]
    counts = result["counts"]
    assert counts["ok"] >= 30 and counts["error"] >= 150  # the mutants reach the renderer and the checks


@pytest.mark.parametrize("seed", [3, 17, 40])
def test_cases_are_reproducible(seed):
    a, b = fuzzer.make_case(seed), fuzzer.make_case(seed)
    assert (a.kind, a.text, a.args) == (b.kind, b.text, b.args)
