"""Safe YAML loading: line numbers, size cap, alias bombs, malformed input, fractions."""
from __future__ import annotations

import time

import pytest

from controller.errors import UserError
from controller.formats import yamlio
from controller.formats.fields import Fields, to_number


def test_line_numbers_of_keys_and_items() -> None:
    data = yamlio.loads("a: 1\nb:\n  - 2\n  - {c: 3}\n", "x.yaml")
    assert data == {"a": 1, "b": [2, {"c": 3}]}
    assert data.line_of("a") == 1
    assert data.line_of("b") == 2
    assert data["b"].line_of(0) == 3
    assert data["b"].line_of(1) == 4


def test_malformed_yaml_names_file_and_line() -> None:
    with pytest.raises(UserError) as err:
        yamlio.loads("a: 1\nb: [1, 2\n", "bad.yaml")
    assert str(err.value).startswith("bad.yaml:")
    assert "malformed YAML" in str(err.value)


def test_duplicate_key_is_refused() -> None:
    with pytest.raises(UserError, match=r"dup\.yaml:2: duplicate key 'a'"):
        yamlio.loads("a: 1\na: 2\n", "dup.yaml")


def test_alias_bomb_is_refused_quickly() -> None:
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, 10):
        prev, cur = chr(96 + i), chr(97 + i)
        lines.append(f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 9) + "]")
    start = time.perf_counter()
    with pytest.raises(UserError, match="alias bomb"):
        yamlio.loads("\n".join(lines) + "\n", "bomb.yaml")
    assert time.perf_counter() - start < 5.0  # generous: the point is that it does not expand 9^10 nodes


def test_huge_file_is_refused_before_parsing(tmp_path) -> None:
    path = tmp_path / "huge.yaml"
    with open(path, "w") as fh:
        fh.write("a: [" + "1," * (5 * 1024 * 1024) + "1]\n")  # ~10 MB
    with pytest.raises(UserError, match="limit"):
        yamlio.load_file(path)


def test_python_tags_are_not_constructed() -> None:
    with pytest.raises(UserError):
        yamlio.loads("a: !!python/object/apply:os.system ['true']\n", "evil.yaml")


def test_missing_file_is_a_user_error(tmp_path) -> None:
    with pytest.raises(UserError, match="cannot read file"):
        yamlio.load_file(tmp_path / "nope.yaml")


@pytest.mark.parametrize("text,value", [("8/11", 8 / 11), ("0.5", 0.5), (3, 3.0), (" 2/3 ", 2 / 3)])
def test_numbers_and_fractions(text, value) -> None:
    assert to_number(text) == pytest.approx(value)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "1/0", "abc", True, None, [1]])
def test_non_numbers_are_refused(bad) -> None:
    assert to_number(bad) is None


def test_fields_errors_carry_the_line() -> None:
    data = yamlio.loads("x: 1\ny: high\nz: .nan\n", "f.yaml")
    fields = Fields(data, "f.yaml", "test mapping")
    assert fields.number("x", lo=0) == 1.0
    with pytest.raises(UserError, match=r"f\.yaml:2: y must be a number"):
        fields.number("y")
    with pytest.raises(UserError, match=r"f\.yaml:3: z must be a finite number"):
        fields.number("z")
    with pytest.raises(UserError, match=r"f\.yaml:1: x must be >= 2"):
        fields.number("x", lo=2)
    with pytest.raises(UserError, match="unknown field 'y'"):
        fields.reject_unknown({"x", "z"})
