"""Reading a scenario's, a profile's or a trace's file: every failure names the file."""

from pathlib import Path

import pytest

from tdpc_net.tomlfile import read_text, read_toml


class BadFile(Exception):
    pass


def test_a_valid_file_is_read(tmp_path):
    f = tmp_path / "ok.toml"
    f.write_text('[forward]\ndelay_ms = 200\n', encoding="utf-8")
    assert read_toml(f, BadFile, "profile") == {"forward": {"delay_ms": 200}}


def test_a_missing_file_is_named_with_what_it_should_have_been(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(BadFile, match=rf"^{missing}: cannot read profile: No such file"):
        read_toml(missing, BadFile, "profile")


def test_invalid_toml_is_named_with_the_parsers_reason(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[forward\ndelay_ms = 1\n", encoding="utf-8")
    with pytest.raises(BadFile, match=rf"^{f}: not valid TOML: .*line 1"):
        read_toml(f, BadFile, "profile")


def test_text_that_is_not_utf8_is_named_with_the_byte(tmp_path):
    f = tmp_path / "latin1.csv"
    f.write_bytes(b"t_s,delay_ms\n0,\xe9\n")
    with pytest.raises(BadFile, match=r"trace\.csv: not UTF-8 text \(invalid continuation byte at byte 15\)"):
        read_text(f, BadFile, "trace", prefix="trace.csv")
    assert isinstance(read_text(Path(__file__), BadFile, "test"), str)
