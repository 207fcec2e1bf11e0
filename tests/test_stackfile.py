"""Stack files: units, exact round trip, clear errors, and random mutations."""

import copy
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st_

from ssstack import StackFileError, example, example_names, read_stack, write_stack
from ssstack.io.examples import example_path
from ssstack.io.stackfile import dumps, stack_from_dict, stack_to_dict
from ssstack.model.units import QuantityError, quantity, vector


def test_units_are_parsed_into_si():
    assert quantity("815 lb", "mass") == pytest.approx(369.6777815, rel=1e-9)
    assert quantity("1709.1 lbf/in", "stiffness") == pytest.approx(299309.274, rel=1e-8)
    assert quantity("2.17e8 dyn/cm", "stiffness") == pytest.approx(2.17e5, rel=1e-12)
    assert quantity("7.5e4 dyn s/cm", "damping") == pytest.approx(75.0, rel=1e-12)
    assert quantity("0.75 in", "length") == pytest.approx(0.01905, rel=1e-12)
    assert quantity(3, "length") == 3.0
    assert vector("[47.5, 36, 8.5] in", "length") == pytest.approx((1.2065, 0.9144, 0.2159))
    assert vector(["1 in", 2, "3 cm"], "length") == pytest.approx((0.0254, 2, 0.03))


@pytest.mark.parametrize("value,kind,msg", [
    ("3 kg", "length", "expected a length"),
    ("1709.1 lbf", "stiffness", "expected a stiffness"),
    ("12 furlongz", "mass", "not a unit"),
    ("kg", "mass", "not a number"),
    ("nan kg", "mass", "not a number"),
    ("1e999 kg", "mass", "finite"),
    ("1 __import__('os')", "mass", "not a unit"),
    (True, "mass", "boolean"),
])
def test_bad_quantities(value, kind, msg):
    with pytest.raises(QuantityError, match=msg):
        quantity(value, kind)


@pytest.mark.parametrize("name", example_names())
def test_round_trip_is_exact(name, tmp_path):
    st = example(name)
    p = tmp_path / "s.toml"
    write_stack(st, p)
    back = read_stack(p)
    assert back == st
    assert dumps(back) == dumps(st)


def _valid():
    return tomllib.loads(example_path("40m-cubes").read_text())


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d["spring"][0].update(between=["ground", "horseshoe9"]),
     r"spring\[0\] 'pad11'\.between: body 'horseshoe9' is not defined \(bodies and nodes: horseshoe1"),
    (lambda d: d["body"][0].update(density="-3 kg/m^3"), r"body\[0\] 'horseshoe1'\.density: must be positive"),
    (lambda d: d["body"][0].update(density="3 kg"), r"body\[0\] 'horseshoe1'\.density: .*expected a density"),
    (lambda d: d["spring"][2].update(kz="3 kg"), r"spring\[2\] 'pad13'\.kz: .*expected a stiffness"),
    (lambda d: d["spring"][2].update(kzz="3 N/m"), r"spring\[2\]\.kzz: unknown key \(did you mean 'kz'\?\)"),
    (lambda d: d["stiffness"]["shear"].update(c="1 N/m"), r"stiffness\.shear\.c: .*expected a damping"),
    (lambda d: d["stack"].update(tfs=["x_cm/q_g"]), r"excitation 'q_g' is not defined"),
    (lambda d: d["stack"].update(nme="x"), r"stack\.nme: unknown key \(did you mean 'name'\?\)"),
])
def test_errors_name_file_key_and_expectation(mutate, match):
    d = _valid()
    mutate(d)
    with pytest.raises(StackFileError, match=r"^my\.toml: .*" + match if "is not defined" not in match
                       else match) as info:
        stack_from_dict(d, "my.toml")
    assert str(info.value).startswith("my.toml")


def _body_file(extra):
    return {"stack": {"name": "t"},
            "body": [{"name": "b", "mass": "2 kg", "cm": [0, 0, 0], **extra}],
            "spring": [{"name": "s", "between": ["ground", "b"], "at": [0, 0, 0], "k": [1, 1, 1]}]}


def test_non_positive_mass():
    with pytest.raises(StackFileError, match=r"body\[0\] 'b'\.mass: must be positive"):
        stack_from_dict({**_body_file({"inertia": [1, 1, 1]}),
                         "body": [{"name": "b", "mass": 0, "cm": [0, 0, 0], "inertia": [1, 1, 1]}]}, "f.toml")


def test_inertia_not_positive_definite():
    with pytest.raises(StackFileError, match=r"body\[0\] 'b'.*positive definite"):
        stack_from_dict(_body_file({"inertia": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}), "f.toml")
    with pytest.raises(StackFileError, match=r"body\[0\] 'b'.*symmetric"):
        stack_from_dict(_body_file({"inertia": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}), "f.toml")


def test_table_frequencies_not_increasing():
    d = _body_file({"inertia": [1, 1, 1]})
    d["spring"][0]["kz"] = {"model": "table", "freq_hz": [0, 10, 5], "re": [1, 2, 3], "im": [0, 1, 1]}
    del d["spring"][0]["k"]
    with pytest.raises(StackFileError, match=r"spring\[0\] 's'\.kz: table frequencies must be strictly increasing"):
        stack_from_dict(d, "f.toml")


def test_inertia_in_other_units_and_full_tensor():
    d = _body_file({"inertia": "[[2, 0.1, 0], [0.1, 3, 0], [0, 0, 4]] lb in^2"})
    st = stack_from_dict(d)
    assert st.bodies[0].inertia[0][1] == pytest.approx(0.1 * 0.45359237 * 0.0254 ** 2)


def test_invalid_toml_and_missing_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[stack\nname = 1")
    with pytest.raises(StackFileError, match=r"bad\.toml: not valid TOML"):
        read_stack(p)
    with pytest.raises(StackFileError, match="cannot read the file"):
        read_stack(tmp_path / "none.toml")


# -- random mutations: a valid stack, or the clean error, never a traceback ---------
_VALUES = st_.one_of(
    st_.none(), st_.booleans(), st_.integers(-5, 5), st_.floats(allow_nan=True, allow_infinity=True),
    st_.text(max_size=8), st_.sampled_from(["1 in", "-2 kg", "3 lbf/in", "[1, 2] in", "[1,2,3] m",
                                            "ground", "top", "x", "nan", "1e400 kg", "[[1,0,0]] kg"]),
    st_.lists(st_.integers(-2, 2), max_size=4), st_.dictionaries(st_.text(max_size=3), st_.integers(), max_size=2),
)


def _paths(d, prefix=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


@st_.composite
def mutated(draw):
    d = _valid() if draw(st_.booleans()) else tomllib.loads(example_path("single-stage-viton").read_text())
    paths = list(_paths(d))
    for _ in range(draw(st_.integers(1, 3))):
        path = draw(st_.sampled_from(paths))
        parent = d
        try:
            for k in path[:-1]:
                parent = parent[k]
            action = draw(st_.sampled_from(["set", "delete", "rename"]))
            if action == "set":
                parent[path[-1]] = draw(_VALUES)
            elif action == "delete":
                del parent[path[-1]]
            elif isinstance(parent, dict):
                parent[str(path[-1]) + draw(st_.sampled_from(["x", "_", "s"]))] = parent.pop(path[-1])
        except (KeyError, IndexError, TypeError):
            pass
    return d


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_stack_files_give_a_stack_or_a_clean_error(data):
    try:
        st = stack_from_dict(copy.deepcopy(data), "fuzz.toml")
    except StackFileError as exc:
        assert str(exc).startswith("fuzz.toml")
        assert "\n" not in str(exc)
        return
    # a valid stack must also write and read back exactly
    assert stack_from_dict(stack_to_dict(st)) == st
