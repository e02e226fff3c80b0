import json

import numpy as np
import pytest

from drone_energy.errors import PolicyFileError
from drone_energy.model import ModelParams
from drone_energy.policies import FailsafePolicy, StaticPolicy, TablePolicy, policy_from_spec
from drone_energy.solver import solve_exact


@pytest.fixture(scope="module")
def table():
    return TablePolicy.from_solution(solve_exact(ModelParams(), dx=0.1))


def test_table_rule(table):
    s, S = table.s[10, 0], table.S[10, 0]
    mean = np.array([s - 5, s - 0.01, s + 0.01, 99.0])
    var = np.full(4, table.var_levels[10, 0])
    a = table.act(10, mean, var, None)
    np.testing.assert_allclose(a, [S - mean[0], S - mean[1], 0.0, 0.0])


def test_table_uses_conservative_column_for_inflated_variance(table):
    t = 10
    nominal = table.var_levels[t, 0]
    s0, _ = table.thresholds(t, np.array([nominal]))
    s2, _ = table.thresholds(t, np.array([nominal + 2 * 1.0]))
    s_big, _ = table.thresholds(t, np.array([1e6]))
    assert s0[0] == table.s[t, 0] and s2[0] == table.s[t, 2] and s_big[0] == table.s[t, -1]
    assert s2[0] > s0[0]


def test_round_trip(tmp_path, table):
    path = tmp_path / "table.json"
    table.save(path)
    loaded = TablePolicy.load(path, expect=ModelParams())
    np.testing.assert_array_equal(loaded.s, table.s)
    np.testing.assert_array_equal(loaded.S, table.S)
    doc = json.loads(path.read_text())
    assert doc["version"] == 1 and doc["model_hash"] == ModelParams().hash() and doc["model"]["fixed_cost"] == 5.0


def test_corrupted_and_foreign_files(tmp_path, table):
    path = tmp_path / "table.json"
    table.save(path)
    text = path.read_text()
    (tmp_path / "trunc.json").write_text(text[: len(text) // 2])
    with pytest.raises(PolicyFileError, match="corrupted"):
        TablePolicy.load(tmp_path / "trunc.json")
    doc = json.loads(text)
    doc["model"]["fixed_cost"] = 6.0  # edited without updating the hash
    (tmp_path / "tampered.json").write_text(json.dumps(doc))
    with pytest.raises(PolicyFileError, match="model_hash"):
        TablePolicy.load(tmp_path / "tampered.json")
    with pytest.raises(PolicyFileError, match="other model parameters.*fixed_cost"):
        TablePolicy.load(path, expect=ModelParams(fixed_cost=6.0))
    (tmp_path / "other.json").write_text(json.dumps({"format": "something"}))
    with pytest.raises(PolicyFileError, match="not a drone_energy"):
        TablePolicy.load(tmp_path / "other.json")


def test_static_and_failsafe():
    st = StaticPolicy(25, 40)
    np.testing.assert_allclose(st.act(0, np.array([20.0, 30.0]), np.ones(2)), [20.0, 0.0])
    fs = FailsafePolicy(30)
    a = fs.act(0, np.array([35.0, 35.0, 35.0]), np.ones(3), np.array([29.0, 31.0, np.nan]))
    np.testing.assert_allclose(a, [65.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        StaticPolicy(50, 40)


def test_specs(tmp_path, table):
    p = ModelParams()
    assert isinstance(policy_from_spec("static:20,40", p), StaticPolicy)
    assert isinstance(policy_from_spec("failsafe:25", p), FailsafePolicy)
    path = tmp_path / "t.json"
    table.save(path)
    assert isinstance(policy_from_spec(str(path), p), TablePolicy)
    for bad in ("static:40", "failsafe:x", "nonsense", "static:50,40"):
        with pytest.raises(PolicyFileError):
            policy_from_spec(bad, p)


def test_a_registered_kind_is_looked_up_like_the_built_in_ones():
    from drone_energy.policies import POLICY_KINDS, register_policy_kind

    p = ModelParams()
    register_policy_kind("half", lambda arg, params: StaticPolicy(float(arg) / 2, float(arg)), "half:PCT")
    try:
        assert policy_from_spec("half:60", p).name == "static:30,60"
        with pytest.raises(PolicyFileError, match="expected half:PCT"):
            policy_from_spec("half:x", p)
        with pytest.raises(PolicyFileError, match="failsafe:PCT, risk:EPS, budget:K, actor:DIR, half:PCT"):
            policy_from_spec("nonsense", p)
    finally:
        del POLICY_KINDS["half"]
