"""The compiled argument check (schema.compile_fields) answers as the full one does."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.audio_ops import OPS_AUDIO
from protocol.errors import ProtocolError
from protocol.schema import Field, OpSpec, compile_fields, validate_args, validate_fields
from protocol.tts_ops import OPS_TTS

SPECS = [spec for ops in (OPS_AUDIO, OPS_TTS) for spec in ops.values()]
COMPILED = [spec for spec in SPECS if compile_fields(spec.args) is not None]

#: values near every kind's edges, of every wire type
VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**64), max_value=2**65),
    st.sampled_from([0, 1, -1, 2**63 - 1, 2**63, 2**64 - 1, 8000, 48000, 192000]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.binary(max_size=8),
    st.lists(st.integers(), max_size=2),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
)


def _full(spec: OpSpec, args: dict[str, Any]) -> dict[str, Any] | None:
    try:
        return validate_fields(spec.args, args, where=spec.name)
    except ProtocolError:
        return None


def test_the_clock_poll_and_most_ops_compile() -> None:
    fast = compile_fields(OPS_AUDIO["get_time"].args)
    assert fast is not None
    assert fast({"device": 0}) == {"device": 0} and fast({}) == {"device": 0}
    assert fast({"device": -1}) is None and fast({"device": 0, "x": 1}) is None
    assert compile_fields((Field("xs", "list", item="int"),)) is None  # the full check only


@pytest.mark.parametrize("spec", COMPILED, ids=lambda s: s.name)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_compiled_check_agrees_with_the_full_one(spec: OpSpec, data: st.DataObject) -> None:
    names = [f.name for f in spec.args]
    keys = data.draw(st.lists(st.sampled_from([*names, "extra"]), unique=True)) if names else []
    args = {k: data.draw(VALUES) for k in keys}
    # and, often, a value the field takes: its default, or a choice
    for f in spec.args:
        if data.draw(st.booleans()):
            if f.choices:
                args[f.name] = data.draw(st.sampled_from(f.choices))
            elif f.has_default:
                args[f.name] = f.default
    fast = compile_fields(spec.args)
    assert fast is not None
    got, want = fast(args), _full(spec, args)
    if got is not None:  # what passes the compiled check passes the full one, equal
        assert got == want
        assert [type(v) for v in got.values()] == [type(v) for v in (want or {}).values()]
    else:  # the full check then runs; validate_args answers it either way
        try:
            assert validate_args(spec, args) == want
        except ProtocolError:
            assert want is None
