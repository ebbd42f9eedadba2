"""A user's own system as a file: what jetgen tells its author when something is wrong.

A file with an error is exit 2 naming the file and the line; a slip in a flat map is refused
when the controller is first built; C generated before the law changed, or with other
build-time options, is refused with the command that refreshes it; and a fixed-point field
too small for the run is reported by name with the time it first saturated.
"""

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from jetgen.cli import main

CAR = Path(__file__).resolve().parents[1] / "examples" / "car.py"


def run_cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def car_file(tmp_path, name="car.py", replace=None):
    """examples/car.py, copied (and edited: replace = (old, new)) into tmp_path."""
    text = CAR.read_text()
    if replace:
        assert replace[0] in text
        text = text.replace(*replace)
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("source, line, cause", [
    ("import jetgen\n\nx = 1 +\n", 3, "SyntaxError"),
    ("import jetgen\n\n\nraise ValueError('no such motor')\n", 4, "ValueError: no such motor"),
    ("from jetgen import NoSuchThing\n", 1, "ImportError"),
    # raised inside a library the file calls: still the file's line
    ("import json\n\nPARAMS = json.loads('{')\n", 3, "JSONDecodeError"),
    ("from jetgen import Chain\n\nCHAIN = Chain(1, 5, [1, 2])\n", 3, "level p = 5"),
])  # fmt: skip
def test_a_file_with_an_error_is_exit_2_naming_the_file_and_the_line(capsys, tmp_path, source,
                                                                    line, cause):  # fmt: skip
    path = tmp_path / "mine.py"
    path.write_text(source)
    code, _, err = run_cli(capsys, "simulate", path)
    assert code == 2 and err.count("\n") == 1
    assert f"{path}:{line}:" in err and cause in err


def simulated_with_law(capsys, tmp_path, law: str, marker: str):
    """simulate of the car with its yaw-rate law replaced by ``law``: (exit code, stderr, the
    file, the line of ``marker`` in it)."""
    path = car_file(tmp_path, replace=("yaw_rate = psi - p.kp * error.error", law))
    code, _, err = run_cli(capsys, "simulate", path)
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if marker in text)
    return code, err, path, line


def test_an_error_in_the_users_law_names_its_line_when_it_is_built(capsys, tmp_path):
    code, err, path, line = simulated_with_law(
        capsys, tmp_path, "yaw_rate = psi - p.kp * error.no_such_field", "no_such_field")
    assert code == 2 and err.count("\n") == 1
    assert f"{path}:{line}: AttributeError" in err


def test_a_misspelt_parameter_is_named_with_the_one_meant_and_the_table(capsys, tmp_path):
    """p.kpp was 'AttributeError: kpp' on the law's line; now it says what p holds."""
    code, err, path, line = simulated_with_law(
        capsys, tmp_path, "yaw_rate = psi - p.kpp * error.error", "p.kpp")
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"jetgen: error: {path}:{line}: AttributeError: p.kpp: no parameter "
                          "'kpp'; did you mean 'kp'? (parameters: k1, k2, k3, k4, kp, eps, L, "
                          "r_ref, w_ref, u1_max, u2_max)"), err  # fmt: skip


def test_a_class_attribute_named_as_no_declaration_is_the_users_own(capsys, tmp_path):
    """An attribute jetgen does not read (tolerance, singular) is left alone: before, it
    shadowed a method of that name and compare was a traceback."""
    path = car_file(tmp_path, replace=declared("tolerance = 1e-5"))
    assert run_cli(capsys, "generate", path, "--variant", "double", "--root", tmp_path)[0] == 0
    code, out, err = run_cli(capsys, "compare", path, "--variant", "double", "--duration", "0.1",
                             "--root", tmp_path)  # fmt: skip
    assert code == 0 and not err and "tolerance 1e-09  ok" in out, err


def test_a_parameter_by_a_name_that_is_none_says_what_p_holds():
    from jetgen.params import Param, Symbols

    p = Symbols([Param("kp", 1.0, "gain"), Param("kd", 0.1, "gain")])
    for key, message in (("kpp", "p['kpp']: no parameter 'kpp'; did you mean 'kp'? "
                                 "(parameters: kp, kd)"),
                         (0, "p[0]: no parameter 0 (parameters: kp, kd)"),
                         ([1], "p[[1]]: no parameter [1] (parameters: kp, kd)")):  # fmt: skip
        with pytest.raises(KeyError) as raised:
            p[key]
        assert raised.value.args == (message,)
    assert p["kd"] is p.kd and not hasattr(p, "ki")


def test_a_file_without_a_system_is_exit_2(capsys, tmp_path):
    path = tmp_path / "empty.py"
    path.write_text("X = 1\n")
    code, _, err = run_cli(capsys, "simulate", path)
    assert code == 2 and "defines no system" in err and str(path.name) in err


def test_what_is_not_a_system_file_says_what_it_is(capsys, tmp_path):
    folder = tmp_path / "robot.py"
    folder.mkdir()
    code, _, err = run_cli(capsys, "list", folder)
    assert code == 2 and f"{folder}: a directory, not a Python file" in err
    path = tmp_path / "plain.py"
    path.write_text("class Car:\n    pass\n\n\nSYSTEM = Car\n")
    code, _, err = run_cli(capsys, "list", path)
    assert code == 2 and err.strip().endswith("plain.py: class Car is not a FlatSystem subclass")


def test_a_slip_in_a_flat_map_is_refused_when_the_controller_is_first_built(capsys, tmp_path):
    # the steering map with the wrong sign of the curvature
    path = car_file(tmp_path, replace=("dy1 * ddy2 - dy2 * ddy1) / speed**3",
                                       "dy2 * ddy1 - dy1 * ddy2) / speed**3"))
    code, _, err = run_cli(capsys, "simulate", path)
    assert code == 2 and "flat maps inconsistent with the model" in err
    residual = float(re.search(r"residual ([0-9.e+-]+)", err).group(1))
    assert residual > 1e-3 and "d/dt phi_x[x3] - f[x3]" in err and "at the jet (x1=" in err
    code, _, err = run_cli(capsys, "simulate", path, "--no-check", "--duration", "1")
    assert code == 0, err  # the escape: the author knows better


TANKS = """\
import casadi as ca

from jetgen import Chain, Controller, FlatSystem, JetScheduler, Param, Scenario, Scheduled
from jetgen import controller
from jetgen.scheduler import binomial_gains


class Tanks(FlatSystem):
    name = "tanks"
    states = ("h1", "h2")
    inputs = ("u",)
    outputs = ("h2",)
    orders = (1,)
    params = (Param("k", 0.1, "pole"), Param("kp", 0.5, "P gain"), Param("A", 154.0, "area"),
              Param("a", 0.5, "orifice"), Param("g", 981.0, "gravity"))
    scenarios = (Scenario("hold", "at 10 cm", {"h1_0": 10.0, "h2_0": 10.0}, duration=2.0,
                          reference=lambda t, p: 10.0 + 0 * t),)

    def model(self, x, u, p):
        q1, q2 = p.a * ca.sqrt(2 * p.g * x[0]), p.a * ca.sqrt(2 * p.g * x[1])
        return ca.vertcat((u - q1) / p.A, (q1 - q2) / p.A)

    def flat_output(self, x, p):
        return x[1]

    def _h1(self, jet, p):  # the upper outflow q1 = A dh2 + q2, as a level: q1 >= 0 only
        return (p.A * jet[0, 1] + p.a * ca.sqrt(2 * p.g * jet[0, 0]))**2 / (2 * p.g * p.a**2)

    def phi_x(self, jet, p):
        return ca.vertcat(self._h1(jet, p), jet[0, 0])

    def phi_u(self, jet, p):
        return p.A * jet.d(self._h1(jet, p)) + p.a * ca.sqrt(2 * p.g * self._h1(jet, p))

    @controller("jsc", "JSC on h2, P on h1")
    def jsc(self, p, options):
        sched = JetScheduler(self.outputs, [Chain(1, 0, binomial_gains(p.k, 1))])
        sj = Scheduled(self, sched)
        return Controller(self, "jsc", sj.u_hat - p.kp * p.A * (self.x[0] - sj.x_hat[0]), sched)


SYSTEM = Tanks
"""
DOMAIN = '    domain = {"h2": (1.0, 80.0), "dh2": (-0.1, 1.0)}\n'


def tanks_file(tmp_path, domain="", replace=None):
    text = TANKS.replace('    orders = (1,)\n', '    orders = (1,)\n' + domain)
    if replace:
        assert replace[0] in text
        text = text.replace(*replace)
    path = tmp_path / "tanks.py"
    path.write_text(text)
    return path


def test_maps_that_hold_on_part_of_the_jets_are_checked_in_the_domain_the_file_declares(
        capsys, tmp_path):  # fmt: skip
    """The lower tank cannot drain faster than its orifice lets it: where A dh2 + q2 < 0
    the map of h1 squares a negative outflow.  Without a domain the check refuses the maps
    and says what to declare; in the declared domain they pass, and a slip there is still
    refused."""
    code, _, err = run_cli(capsys, "simulate", tanks_file(tmp_path))
    assert code == 2 and "flat maps inconsistent with the model" in err
    assert "where they hold on part of the jets only, declare that domain" in err
    code, out, err = run_cli(capsys, "simulate", tanks_file(tmp_path, DOMAIN))
    assert code == 0 and "h2=10," in out, err
    slip = tanks_file(tmp_path, DOMAIN, ("return p.A * jet.d(", "return -p.A * jet.d("))
    code, _, err = run_cli(capsys, "simulate", slip)
    assert code == 2 and "inconsistent" in err and "inside the declared domain" in err
    assert "d/dt phi_x[h1] - f[h1]" in err


def test_a_system_without_a_domain_is_checked_on_the_standard_normal_jets_as_before():
    """The domain draws after the normal ones, so a system that declares none is checked at
    the very jets it was before: its worst jet is one of seed 0's standard-normal draws."""
    from jetgen import systems

    car = systems.load(str(CAR))
    report = car.check_consistency()
    n = len(report.worst_point)
    rng = np.random.default_rng(0)
    draws = [tuple(rng.standard_normal(n)) for _ in range(4 * report.samples)]
    assert tuple(v for _, v in report.worst_point) in draws


@pytest.mark.parametrize("domain, message", [
    ('    domain = {"dh3": (0.0, 1.0)}\n',
     "tanks: domain of dh3, which is no jet; jets: h2, dh2, ddh2, dddh2"),
    ('    domain = {"dh2": (1.0, -1.0)}\n',
     "tanks: domain of dh2 must be two finite numbers lo < hi, got (1.0, -1.0)"),
    ('    domain = {"dh2": (0.0, float("inf"))}\n',
     "tanks: domain of dh2 must be two finite numbers lo < hi, got (0.0, inf)"),
    ('    domain = {"dh2": 1.0}\n',
     "tanks: domain of dh2 must be two finite numbers lo < hi, got 1.0"),
    ('    domain = {"dh2": "12"}\n',
     "tanks: domain of dh2 must be two finite numbers lo < hi, got '12'"),
    ('    domain = {"dh2": (-1e308, 1e308)}\n',
     "tanks: domain of dh2 is too wide to draw from: 1e+308 - (-1e+308) overflows"),
    ('    domain = None\n',
     "tanks: domain must be a dict of jet names to (lo, hi), got NoneType"),
])  # fmt: skip
def test_a_domain_that_is_no_interval_of_a_jet_is_refused_by_name(capsys, tmp_path, domain,
                                                                  message):  # fmt: skip
    path = tanks_file(tmp_path, domain)
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1)
                if text.startswith("class Tanks"))  # fmt: skip
    code, _, err = run_cli(capsys, "list", path)
    assert code == 2 and err.strip() == f"jetgen: error: {path}:{line}: {message}"


RANGES = '"x1": (-100.0, 100.0), '
CLAIMS = "fixed_claims = "


def declared(line: str) -> tuple[str, str]:
    """The replacement that declares ``line`` in the car's class (before its fixed claims)."""
    return CLAIMS, f"{line}\n    {CLAIMS}"


@pytest.mark.parametrize("replace, message", [
    # a field's range sizes its format: each a finite interval an int32 field can hold
    ((RANGES, '"x1": (100.0, -100.0), '),
     "car: range of x1 must be two finite numbers lo < hi, got (100.0, -100.0)"),
    ((RANGES, '"x1": (-float("inf"), 100.0), '),
     "car: range of x1 must be two finite numbers lo < hi, got (-inf, 100.0)"),
    ((RANGES, '"x1": "wide", '), "car: range of x1 must be two finite numbers lo < hi, got "
     "'wide'"),  # a traceback before  # fmt: skip
    (('Param("L", 3.0, "wheelbase", "m")', 'Param("L", float("nan"), "wheelbase", "m")'),
     "car: parameter L's default must be a finite number (or None), got nan"),
    (('Param("L", 3.0, "wheelbase", "m")', 'Param("L", 3.0, "wheelbase", "m", range=(5, 1))'),
     "car: range of parameter L must be two finite numbers lo < hi, got (5, 1)"),
    (("orders = (1, 1)", "orders = (1, -1)"), "car: orders are whole numbers r_i >= 0 (a flat "
     "output's relative degree less one), got (1, -1)"),
    (("orders = (1, 1)", "orders = (1, 1.0)"), "car: orders are whole numbers r_i >= 0"),
    (('angles = ("x3",)', 'angles = ("theta",)'),
     "car: angles 'theta' are no states; states: x1, x2, x3"),
    (('angles = ("x3",)', 'angles = "x3"'), "car: angles must be a tuple of state names, got "
     "'x3'"),  # not the states 'x' and '3'  # fmt: skip
    ((RANGES, '1: (-100.0, 100.0), '), "car: ranges are by field or jet name, got 1"),
    # a tolerance of its own: by variant, for compared states, a positive number
    (declared('tolerances = {"fixd": 1e-5}'),
     "car: tolerances are by variant (double, float, fixed), got 'fixd'"),
    (declared('tolerances = {"fixed": {"x4": 1e-5}}'),
     "car: tolerances['fixed'] names 'x4', which is no compared state; compared: x1, x2, x3"),
    (declared('tolerances = {"fixed": {"x1": -1e-5}}'),
     "car: tolerances['fixed']['x1'] must be a positive finite number, got -1e-05"),
    (declared('tolerances = {"float": "1e-5"}'),
     "car: tolerances['float'] must be a positive finite number, got '1e-5'"),
    (declared('tolerances = 1e-5'),
     "car: tolerances must be a dict by variant (double, float, fixed), got float"),
    (declared('tolerances = {"fixed": {None: 1e-5}}'),
     "car: tolerances['fixed'] names None, which is no compared state; compared: x1, x2, x3"),
    (declared('tolerances = {"fixed": True}'),
     "car: tolerances['fixed'] must be a positive finite number, got True"),
    (declared('tolerances = {"fixed": {"x2": float("nan")}}'),
     "car: tolerances['fixed']['x2'] must be a positive finite number, got nan"),
    (declared('tolerances = {"double": float("inf")}'),
     "car: tolerances['double'] must be a positive finite number, got inf"),
    (('("jsc", "circle"))', '("jsc", "cirlce"))'), "car: fixed_claims holds (controller, "
     "scenario) pairs of its own; ('jsc', 'cirlce') is none (controllers: jsc; scenarios: "
     "circle, parking)"),
])  # fmt: skip
def test_a_declaration_that_would_size_or_claim_nothing_is_refused_with_the_class_line(
        capsys, tmp_path, replace, message):  # fmt: skip
    """Each was taken before: a range (100, -100), infinite or of 1e12 sized a format from
    it, one written as a string was a traceback; a NaN default failed as singular jets; a
    misspelt angle or claim was never compared."""
    path = car_file(tmp_path, replace=replace)
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1)
                if text.startswith("class Car"))  # fmt: skip
    code, _, err = run_cli(capsys, "list", path)
    assert code == 2 and err.startswith(f"jetgen: error: {path}:{line}: {message}"), err
    assert err.count("\n") == 1


ONE_TANK = '''
import casadi as ca
from jetgen import (Chain, Controller, FlatSystem, JetScheduler, Param, Scenario, Scheduled,
                    controller)


def fill(t, p):
    s = ca.fmin(t / 5, 1)
    return 1 + s * s * (3 - 2 * s)


class Tank(FlatSystem):
    name = "tank1"
    states = ("h",)
    inputs = ("u",)
    outputs = ("h",)
    orders = (0,)
    ranges = {"h": (0.0, 8.0), "dh": (-2.0, 2.0)}
    params = (Param("A", 1.0, "area"), Param("a", 0.1, "orifice"), Param("k", 2.0, "pole"))
    scenarios = (Scenario("fill", "1 to 2 m", {"h_0": 1.0}, duration=10.0, reference=fill),)
    domain = {"h": (0.5, 5.0)}

    def model(self, x, u, p):
        return (u[0] - p.a * ca.sqrt(x[0])) / p.A

    def flat_output(self, x, p):
        return x[0]

    def phi_x(self, jet, p):
        return jet[0, 0]

    def phi_u(self, jet, p):
        return p.A * jet[0, 1] + p.a * ca.sqrt(jet[0, 0])

    @controller("jsc", "r = 0: dh scheduled from h, no filter state")
    def jsc(self, p, options):
        scheduler = JetScheduler(self.outputs, [Chain(0, 0, [-p.k])])
        return Controller(self, "jsc", Scheduled(self, scheduler).u_hat, scheduler)


SYSTEM = Tank
'''


def test_a_range_no_fixed_point_field_holds_is_refused_by_the_fixed_point_alone(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """A Young modulus of 2e11 Pa is a range double and float hold; a fixed-point field
    (int32) cannot, and generate says so instead of sizing a format that cannot."""
    from jetgen.codegen import fixemit

    monkeypatch.chdir(tmp_path)
    # a heading read modulo 2 pi is a binary angle: a range declared for it sizes nothing
    wound = car_file(tmp_path, "wound.py", replace=(RANGES, RANGES + '"x3": (-1e12, 1e12), '))
    code, out, err = run_cli(capsys, "generate", wound, "--variant", "fixed", "--report",
                             "--out", tmp_path / "wound")  # fmt: skip
    assert code == 0, err
    assert re.search(r"\n  x3 +int32_t +turns +any angle \(wraps\) ", out), out
    path = car_file(tmp_path, replace=(RANGES, '"x1": (-1e12, 1e12), '))
    assert run_cli(capsys, "generate", path, "--variant", "double")[0] == 0

    def recorded(*_):  # said before a closed loop is recorded, which can take long
        raise AssertionError("a closed loop was recorded before the range was refused")

    monkeypatch.setattr(fixemit, "_recorded", recorded)
    code, _, err = run_cli(capsys, "generate", path, "--variant", "fixed")
    assert code == 2 and err.count("\n") == 1, err
    assert "car: the range of x1, (-1e+12, 1e+12), is more than a fixed-point field holds, " \
        "which is within +-1e9 (generate --range x1=LO:HI overrides it)" in err, err  # fmt: skip
    assert not (tmp_path / "generated" / "car" / "jsc" / "fixed").exists()
    # a speed the reference and the scheduler inherit: the declaration is named
    path = car_file(tmp_path, replace=('"dx1": (-16.0, 16.0)', '"dx1": (-1e12, 1e12)'))
    code, _, err = run_cli(capsys, "generate", path, "--variant", "fixed")
    assert code == 2 and "car: the range of dx1 (field dx1_ref), (-1e+12, 1e+12)" in err, err
    assert "--range dx1=LO:HI" in err


def test_numpy_numbers_declare_as_python_numbers_do_and_fingerprint_alike(tmp_path):
    """An order, a default or a range computed with numpy is as good as one written out, and
    the fingerprint does not depend on how numpy prints it (np.float64(3.0) under numpy 2)."""
    from jetgen import systems
    from jetgen.codegen import declarations

    plain = systems.load(str(car_file(tmp_path, "plain.py")))
    text = car_file(tmp_path, "numpy.py", replace=("orders = (1, 1)",
                                                    "orders = (np.int64(1), 1)")).read_text()
    text = "import numpy as np\n" + text.replace('Param("L", 3.0,', 'Param("L", np.float64(3),')
    (tmp_path / "numpy.py").write_text(text.replace(RANGES, '"x1": np.array([-100.0, 100]), '))
    numpy = systems.load(str(tmp_path / "numpy.py"))
    assert declarations(numpy) == declarations(plain)


@pytest.mark.parametrize("name, said", [
    ("guard", "controller state 'guard' is the name of a field the generated C adds to the "
     "state; rename it"),  # cffi refused the duplicate member
    ("derived_0", "controller state 'derived_0' is the name of a field the generated C adds"),
    ("e", "controller state 'e' is named as the trajectories' column e"),  # e overwrote it
    ("h1", "controller state 'h1' is named as the state h1"),
])  # fmt: skip
def test_a_controller_memory_named_as_a_field_the_c_adds_is_refused(
        capsys, tmp_path, monkeypatch, name, said):  # fmt: skip
    """The state struct holds guard, saturations and derived_k beside the controller's own
    states, and a trajectory has t, status and e beside them."""
    monkeypatch.chdir(tmp_path)
    path = tanks_file(tmp_path, DOMAIN, replace=(
        '        return Controller(self, "jsc", sj.u_hat - p.kp * p.A * (self.x[0] - sj.x_hat[0]), '
        'sched)',
        '        from jetgen import Memory\n'
        f'        held = ca.SX.sym("{name}")\n'
        '        return Controller(self, "jsc", sj.u_hat - p.kp * p.A * (self.x[0] - sj.x_hat[0]) '
        '+ 0 * held, sched, memory=[Memory(held, held + 1)])'))
    code, _, err = run_cli(capsys, "generate", path, "--variant", "double")
    assert code == 2 and err.count("\n") == 1, err
    assert f"tanks/jsc: {said}" in err, err
    assert not (tmp_path / "generated").exists()


def test_an_option_name_the_header_cannot_spell_is_refused(capsys, tmp_path):
    """A structural option's name is in the header's OPTIONS string: a quote in it made a
    header gcc refused."""
    path = car_file(tmp_path, replace=("class Car(FlatSystem):", 'class Car(FlatSystem):\n'
                                       '    options = (Option(\'te"st\', "a", ("a", "b"), "x"),)'))
    path.write_text("from jetgen import Option\n" + path.read_text())
    code, _, err = run_cli(capsys, "list", path)
    assert code == 2 and "option 'te\"st' is not a C identifier" in err, err


def test_a_plant_whose_names_the_loop_already_has_is_refused_when_the_run_is_prepared(
        tmp_path):  # fmt: skip
    """A plant of the system's own (in its coordinates, with memory) adds columns and *_0
    parameters: a memory named u would be the input's column as well."""
    from jetgen import systems
    from jetgen.errors import JetgenError
    from jetgen.sim import prepare

    path = tanks_file(tmp_path, DOMAIN, replace=("SYSTEM = Tanks", """\
from jetgen.plant import ModelPlant


class Odometer(ModelPlant):
    memory = ("u",)


class Counted(Tanks):
    name = "tanks-counted"

    def make_plants(self):
        return [ModelPlant(self), Odometer(self, "odometer")]


SYSTEM = Counted"""))
    system = systems.load(str(path))
    assert prepare(system, "jsc", "hold").plant.name == "model"
    with pytest.raises(JetgenError, match="tanks-counted/jsc on plant odometer: two columns "
                                          "are named 'u'"):  # fmt: skip
        prepare(system, "jsc", "hold", {"plant": "odometer"})


def test_a_plant_with_its_own_coordinates_and_memory_named_as_the_model_states_runs(tmp_path):
    """A plant whose memory is the sampled model state writes those columns itself: the model
    states are no second column of them (the check refused such a plant at first)."""
    from jetgen import systems
    from jetgen.errors import JetgenError
    from jetgen.sim import prepare

    path = tanks_file(tmp_path, DOMAIN, replace=("SYSTEM = Tanks", """\
from jetgen.plant import ModelPlant


class Sampled(ModelPlant):
    memory = ("h1", "h2")
    states = ("l1", "l2")

    def __init__(self, system, name="sampled"):
        super().__init__(system, name)
        self.states = ("l1", "l2")
        self.xp = ca.vertcat(*(ca.SX.sym(n) for n in self.states))

    @property
    def initial_names(self):
        return ("h1", "h2")


class Twice(ModelPlant):
    @property
    def initial_names(self):
        return ("h1", "h2", "h1")


class Own(Tanks):
    name = "tanks-own"

    def make_plants(self):
        return [ModelPlant(self), Sampled(self), Twice(self, "twice")]


SYSTEM = Own"""))
    system = systems.load(str(path))
    assert prepare(system, "jsc", "hold", {"plant": "sampled"}).plant.name == "sampled"
    with pytest.raises(JetgenError, match="on plant twice: two parameters are named 'h1_0'"):
        prepare(system, "jsc", "hold", {"plant": "twice"})


def test_a_plant_in_its_own_coordinates_with_a_memory_of_its_own_has_the_model_columns(
        capsys, tmp_path):  # fmt: skip
    """Levels in mm and a count of samples as memory: the model states, which neither its
    states nor its memory name, come from its measurement of its state, and the flat output's
    error from them (they were a KeyError traceback)."""
    path = tanks_file(tmp_path, DOMAIN, replace=("SYSTEM = Tanks", """\
from jetgen.plant import ModelPlant


class Millimetres(ModelPlant):
    memory = ("samples",)

    def __init__(self, system, name="mm"):
        super().__init__(system, name)
        self.states = ("l1", "l2")
        self.xp = ca.vertcat(*(ca.SX.sym(n) for n in self.states))

    @property
    def initial_names(self):
        return ("h1", "h2")

    def initial_state(self, values):
        return 10 * super().initial_state({"l1_0": values["h1_0"], "l2_0": values["h2_0"]})

    def rhs(self, xp, u, p, t):
        return 10 * self.system.plant(xp / 10, u, p, t)

    def measure(self, xp, p):
        return xp / 10

    def sample(self, xp, mp, p):
        return self.measure(xp, p), mp + 1


class Own(Tanks):
    name = "tanks-mm"

    def make_plants(self):
        return [ModelPlant(self), Millimetres(self)]


SYSTEM = Own"""))
    common = ["simulate", path, "--scenario", "hold", "--period", "0.01", "--set", "h2_0=12"]
    runs = []
    for extra in ([], ["--set", "plant=mm"]):
        code, _, err = run_cli(capsys, *common, *extra, "--csv", tmp_path / "run.csv")
        assert code == 0, err
        runs.append(np.genfromtxt(tmp_path / "run.csv", delimiter=",", names=True))
    model, mm = runs
    # the memory written at t is the one after the sample at t: 201 samples in 2 s
    assert np.allclose(mm["h2"], mm["l2"] / 10) and mm["samples"][-1] == 201
    assert np.allclose(mm["h2"], model["h2"]) and np.allclose(mm["e"], model["e"])
    assert model["h2"][0] == 12.0 and 10.0 < model["h2"][-1] < 11.95  # on its way to 10 cm


def test_generate_names_the_fixed_fields_only_the_scenarios_size_with_what_would_size_them(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """A field sized by the scenarios' runs alone saturates on a run beyond them, an hour
    into it perhaps: generate says which, and what sizes each (a range, a limit); a system
    that declares them all hears nothing of it (the car)."""
    monkeypatch.chdir(tmp_path)
    path = tanks_file(tmp_path, DOMAIN)
    code, out, err = run_cli(capsys, "generate", path, "--variant", "fixed")
    assert code == 0, err
    assert out.splitlines()[1] == (
        "  sized by its scenarios' runs alone (x4), beyond which they saturate: h1, h2, "
        "h2_ref, dh2_ref, ddh2_ref, chi1 (declare their ranges, or --range NAME=LO:HI); u "
        "(declare a limit)")  # fmt: skip
    declared = tanks_file(tmp_path, DOMAIN, replace=('    orders = (1,)\n', (
        '    orders = (1,)\n    limits = {"u": 500.0}\n    ranges = {"h1": (0.0, 80.0), "h2": '
        '(0.0, 80.0), "dh2": (-5.0, 5.0), "ddh2": (-5.0, 5.0)}\n')))  # fmt: skip
    code, out, err = run_cli(capsys, "generate", declared, "--variant", "fixed", "--out",
                             tmp_path / "declared")  # fmt: skip
    assert code == 0 and out.splitlines() == [f"generated {tmp_path / 'declared'}"], out + err
    code, out, _ = run_cli(capsys, "generate", car_file(tmp_path), "--variant", "fixed")
    assert code == 0 and len(out.splitlines()) == 1 and "sized by" not in out, out
    # a limit given as a parameter of recorded values: its range is what would size it
    code, out, _ = run_cli(capsys, "generate", "unicycle", "--controller", "jsc", "--variant",
                           "fixed", "--out", tmp_path / "robot")  # fmt: skip
    assert code == 0 and out.splitlines()[1].endswith(
        ": u2 (the range of w_max, the limit, is not declared: Param(..., range=(LO, HI)), or "
        "--range w_max=LO:HI)"), out  # fmt: skip
    # a declared limit beyond 2^20 holds its command too (it was left to the scenarios)
    big = car_file(tmp_path, "big.py", replace=('"u1": 20.0', '"u1": 1e6'))
    code, out, _ = run_cli(capsys, "generate", big, "--variant", "fixed", "--report", "--out",
                           tmp_path / "big")  # fmt: skip
    assert code == 0 and "sized by" not in out, out
    assert re.search(r"\n  u1 +int32_t +\S+ +\[-2e\+06, 2e\+06\] +\S+ proven", out), out


def test_a_memory_that_grows_without_bound_leaves_the_others_proven_bounded(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """A count of samples (n + 1 from any interval) is not provably bounded; the previous
    sample of the declared h2 is.  The count used to leave every memory of its controller
    recorded from the scenarios (the robot's jsc-switching: its held heading, previous chi and
    dwell timer, by its count of switches)."""
    monkeypatch.chdir(tmp_path)
    law = ('        return Controller(self, "jsc", sj.u_hat - p.kp * p.A * (self.x[0] - '
           'sj.x_hat[0]), sched)')
    counted = ("        from jetgen import Memory\n\n"
               '        n, previous = ca.SX.sym("n"), ca.SX.sym("previous")\n'
               "        memory = [Memory(n, n + 1, integer=True), Memory(previous, self.x[1])]\n"
               '        return Controller(self, "jsc", sj.u_hat - p.kp * p.A * (self.x[0] - '
               "sj.x_hat[0]),\n                          sched, memory=memory)")  # fmt: skip
    path = tanks_file(tmp_path, DOMAIN + '    ranges = {"h2": (0.0, 80.0)}\n',
                      replace=(law, counted))  # fmt: skip
    code, out, err = run_cli(capsys, "generate", path, "--variant", "fixed", "--report")
    assert code == 0, err
    assert re.search(r"\n  previous +int32_t +\S+ +\[-10, 80\] +\S+ proven", out), out
    assert re.search(r"\n  n +int32_t +\S+ +\S+ +\S+ recorded", out), out


def test_a_first_order_system_has_order_zero_and_runs_in_fixed_point(capsys, tmp_path,
                                                                      monkeypatch):  # fmt: skip
    """r = 0 (relative degree 1: u from y and dy) is an order too: a tank filled through its
    inflow, from Python to the fixed C."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tank.py").write_text(ONE_TANK)
    code, out, _ = run_cli(capsys, "simulate", "tank.py")
    assert code == 0 and re.search(r"t=10 s: h=2(\.0+\d?)?, ", out), out
    assert run_cli(capsys, "generate", "tank.py", "--variant", "fixed")[0] == 0
    code, out, _ = run_cli(capsys, "compare", "tank.py", "--variant", "fixed")
    assert code == 0 and re.search(r"\n  h +max \|C - Python\| = \S+ +tolerance \S+ +ok", out)


def test_a_command_that_is_not_finite_is_named_before_the_state_it_makes_so(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """A tank started below empty: the law's sqrt(h) of -1 m is no number.  The loop is named
    by the command that left the law's domain, where the state still was finite, not by the
    level it made non-finite one sample later (a planar drone in free fall said "x is not
    finite from t = 0.005 s" of a torque that was NaN at t = 0); sampled, the step's safe
    output leaves the plant's own sqrt to fail, and that is said of the level."""
    from jetgen import systems
    from jetgen.errors import JetgenError
    from jetgen.sim import PythonStep, prepare

    monkeypatch.chdir(tmp_path)
    (tmp_path / "tank.py").write_text(ONE_TANK)
    code, _, err = run_cli(capsys, "simulate", "tank.py", "--set", "h_0=-1")
    assert code == 2 and err.startswith("jetgen: error: the closed loop diverged: the command u "
                                        "is not finite at t = 0 s, where the loop's state is still "
                                        "finite:"), err
    assert err.count("\n") == 1
    code, _, err = run_cli(capsys, "simulate", "tank.py", "--set", "h_0=-1", "--period", "0.01")
    assert code == 2 and err == ("jetgen: error: the closed loop diverged: h is not finite from "
                                 "t = 0.01 s\n"), err

    class Unguarded(PythonStep):  # a step without the C's safe output
        def step(self, meas, ref):
            u, _, st = self._evaluate(meas, ref, self.z, self.p)
            return np.asarray(u).ravel(), float(st[0])

    run = prepare(systems.load("tank.py"), "jsc", "fill", {"h_0": -1.0})
    with pytest.raises(JetgenError, match=r"the command u is not finite at t = 0 s, where"):
        run.simulate(duration=0.1, period=0.01, implementation=Unguarded)


def test_a_system_holds_its_comparisons_to_the_tolerances_it_declares(capsys, tmp_path,
                                                                     monkeypatch):  # fmt: skip
    """A tank of a size the table does not fit declares its own: compare holds h to it (and
    fails outside it, exit 1), list shows it; what it leaves out is the table's."""
    monkeypatch.chdir(tmp_path)
    own = ONE_TANK.replace('    domain = ', '    tolerances = {"fixed": {"h": 1e-15}, '
                           '"float": 3e-2}\n    domain = ')  # fmt: skip
    (tmp_path / "tank.py").write_text(own)
    assert run_cli(capsys, "generate", "tank.py")[0] == 0
    code, out, _ = run_cli(capsys, "compare", "tank.py", "--variant", "fixed")
    assert code == 1 and re.search(r"\n  h +max \|C - Python\| = \S+ +tolerance 1e-15 +OUTSIDE",
                                   out), out  # fmt: skip
    code, out, _ = run_cli(capsys, "compare", "tank.py", "--variant", "float")
    assert code == 0 and re.search(r"\n  h +max .* tolerance 3e-02 +ok", out), out
    code, out, _ = run_cli(capsys, "compare", "tank.py", "--variant", "double")
    assert code == 0 and re.search(r"\n  h +max .* tolerance 1e-09 +ok", out), out  # the table's
    (tmp_path / "tank.py").write_text(own.replace('"float": 3e-2', '"float": 1.5e-3'))
    code, out, _ = run_cli(capsys, "compare", "tank.py", "--variant", "float")
    assert code == 0 and re.search(r"\n  h +max .* tolerance 0\.0015 +ok", out), out  # whole
    (tmp_path / "tank.py").write_text(own)
    code, out, _ = run_cli(capsys, "list", "tank.py")
    assert out.endswith("  tolerances, |C - Python| (its own where declared, else the "
                        "table's):\n    double           h 1e-09\n    float            h 0.03\n"
                        "    fixed            h 1e-15\n"), out  # fmt: skip


def edited(text: str, edits) -> str:
    """``text`` with each (old, new) of ``edits`` replaced, every old one found."""
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    return text


SMALL_ORIFICE = ('Param("a", 0.1, "orifice")', 'Param("a", 3e-8, "orifice")')
TINY_ORIFICE = ('Param("a", 0.1, "orifice")', 'Param("a", 3e-12, "orifice")')
SCALED_MODEL = ("return (u[0] - p.a * ca.sqrt(x[0])) / p.A",
                "return (u[0] - p.a * ca.sqrt(x[0]) * 1e6) / p.A")
SCALED_MAP = ("return p.A * jet[0, 1] + p.a * ca.sqrt(jet[0, 0])",
              "return p.A * jet[0, 1] + p.a * ca.sqrt(jet[0, 0]) * 1e6")
FILL = 'duration=10.0, reference=fill),)'


@pytest.mark.parametrize("edits, named", [
    # Q40 is the finest format a parameter takes: a smaller unit helps
    ([TINY_ORIFICE], "a = 3e-12 (Q-9.40, the finest format: {off:.2g} % off; give it in a "
     "smaller unit)"),
    # a declared range sizes the field: a narrower one helps
    ([('Param("a", 0.1, "orifice")', 'Param("a", 1e-5, "orifice", range=(0, 1000))')],
     "a = 1e-05 (Q10.21, sized by its declared range: {off:.2g} % off; narrow the range)"),
    # another scenario's value sizes it: the field holds both
    ([SMALL_ORIFICE, (FILL, FILL[:-2] + ', Scenario("wide", "a wide orifice", {"h_0": 1.0, '
      '"a": 2.0}, duration=1.0, reference=fill),)')],
     "a = 3e-08 (Q3.28, which holds its largest value, 2: {off:.2g} % off)"),
    # held finely itself, but a value the step computes from it (a sqrt(h), about 4e-8) is
    # sized at Q30 at most
    ([SMALL_ORIFICE, SCALED_MODEL, SCALED_MAP],
     "a (in Q-9.40, but a value computed from it, 4.2e-08, keeps 6 significant bits in Q1.30; "
     "give it in a smaller unit)"),
    # a command of 3e-7 (an area of 1e-6 m^2): its format is sized by the range proven from
    # the fields it is computed from
    ([SMALL_ORIFICE, ('Param("A", 1.0, "area")', 'Param("A", 1e-6, "area")')],
     "A (in Q1.30, but a value computed from it, 3.4e-07, keeps 2 significant bits in Q8.23; "
     "give it in a smaller unit), a (in Q-9.40, but a value computed from it, 3.4e-07, keeps 2 "
     "significant bits in Q8.23; give it in a smaller unit), u (seen up to 3.4e-07: 2 "
     "significant bits in Q8.23, sized by the range proven from the fields it is computed "
     "from; give it in a smaller unit)"),
    # a command of 3e-10, below one unit of its format: lost entirely (h 1.0 off), named
    ([('Param("A", 1.0, "area")', 'Param("A", 1e-9, "area")'),
      ('Param("a", 0.1, "orifice")', 'Param("a", 0.0, "orifice")')],
     "u (seen up to 3e-10: no significant bit in Q8.23, sized by the range proven from the "
     "fields it is computed from; give it in a smaller unit)"),
])  # fmt: skip
def test_generate_names_a_parameter_its_field_holds_coarsely(capsys, tmp_path, monkeypatch,
                                                             edits, named):  # fmt: skip
    """A quantity too small even for Q40 (an orifice of 3e-12 m^2: 2 significant bits) would
    run another tank without a word.  generate names it, with how far off its field holds it
    and what sizes the field; the tank as it was hears nothing of it."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tank.py").write_text(edited(ONE_TANK, edits))
    code, out, _ = run_cli(capsys, "generate", "tank.py", "--variant", "fixed")
    held = re.search(r"a = (\S+) \(Q-?\d+\.(\d+)", out)
    value, f = (float(held.group(1)), int(held.group(2))) if held else (1.0, 0)
    off = 100 * abs(round(value * 2**f) / 2**f - value) / value
    said = [line for line in out.splitlines() if "coarsely" in line]
    assert code == 0 and said == [
        "  held coarsely by their fixed-point fields: " + named.format(off=off)], out
    (tmp_path / "tank.py").write_text(ONE_TANK)
    code, out, _ = run_cli(capsys, "generate", "tank.py", "--variant", "fixed")
    assert code == 0 and "coarsely" not in out, out


@pytest.mark.parametrize("edits, held", [
    ([], "Q1.30"),  # 0.1: Q30 holds it to 31 bits, and it stays there
    ([SMALL_ORIFICE], "Q-9.40"),  # 3e-8: 5 bits in Q30, 15 in Q40
    # a declared range of its size: Q40 too (Q30 before, whatever the range)
    ([('Param("a", 0.1, "orifice")', 'Param("a", 3e-8, "orifice", range=(0, 1e-6))')],
     "Q-9.40"),
    # values 1e-9 and 0.1: the largest sizes it, Q-1.32, which would be the binary angles'
    # TURNS; Q0.31 instead
    ([(FILL, FILL[:-2] + ', Scenario("tiny", "a tiny orifice", {"h_0": 1.0, "a": 1e-9}, '
      'duration=1.0, reference=fill),)')], "Q0.31"),
])  # fmt: skip
def test_a_parameter_q30_holds_coarsely_takes_a_finer_format(capsys, tmp_path, monkeypatch,
                                                             edits, held):  # fmt: skip
    """An orifice of 3e-8 m^2 keeps 5 significant bits in Q30 (0.6 % off): its field is Q40,
    where it keeps 15; the tank's other parameters keep their formats (and every field of the
    shipped systems its own: none is that small), and the fixed C follows Python."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tank.py").write_text(edited(ONE_TANK, edits))
    code, out, _ = run_cli(capsys, "generate", "tank.py", "--variant", "fixed", "--report")
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("  ")}
    assert code == 0 and rows["a"][2] == held and rows["A"][2] == "Q2.13", out
    header = (tmp_path / "generated" / "tank1" / "jsc" / "fixed" / "tank1_jsc_fixed.h").read_text()
    assert re.search(rf"_Q_a {held.split('.')[1]} /\* \|a\| < \S+ \*/", header)  # its range
    code, out, _ = run_cli(capsys, "compare", "tank.py", "--variant", "fixed")
    assert code == 0, out


HOLD = 'Scenario("hold", "at 10 cm", {"h1_0": 10.0, "h2_0": 10.0}, duration=2.0,'


@pytest.mark.parametrize("declared, message", [
    # the control period of the generated C
    ("    period = 0.0\n", "tanks: period (the control period of the generated C) must be a "
     "positive number of seconds, got 0.0"),
    ("    period = '0.01'\n", "tanks: period (the control period of the generated C) must be a "
     "positive number of seconds, got '0.01'"),
    ("    period = float('nan')\n", "tanks: period (the control period of the generated C) must "
     "be a positive number of seconds, got nan"),
    # a scenario sampled at another period than the C's runs its C at another rate
    (("duration=2.0,", "duration=2.0, period=0.005,"),
     "tanks: scenario 'hold' samples at 0.005 s, but the generated C steps at the system's "
     "period, 0.01 s; declare period = 0.005 in the class, or leave the scenario's out "
     "(continuous)"),
    (("duration=2.0,", "duration=2.0, period=0.01 + 1e-9,"),  # apart by less than %g shows
     "tanks: scenario 'hold' samples at 0.010000001 s, but the generated C steps at the "
     "system's period, 0.01 s; declare period = 0.010000001 in the class, or leave the "
     "scenario's out (continuous)"),
    (("duration=2.0,", "duration=2.0, period=1 / 300,"),  # advice that reads back as given
     "tanks: scenario 'hold' samples at 0.0033333333333333335 s, but the generated C steps at "
     "the system's period, 0.01 s; declare period = 0.0033333333333333335 in the class, or "
     "leave the scenario's out (continuous)"),
    (("duration=2.0,", "duration=2.0, period=-0.01,"),
     "tanks: scenario 'hold': period must be a positive number of seconds or None "
     "(continuous), got -0.01"),
    (("duration=2.0,", "duration='2',"),
     "tanks: scenario 'hold': duration must be a positive number of seconds, got '2'"),
    (("duration=2.0,", "duration=0.001, period=0.01,"),
     "tanks: scenario 'hold': duration 0.001 s is shorter than its period 0.01 s"),
    (("duration=2.0,", "duration=2.0, controller='pi',"),
     "tanks: scenario 'hold' names no controller of tanks: 'pi'; controllers: jsc"),
    (("duration=2.0,", "duration=2.0, controllers='jsc',"),
     "tanks: scenario 'hold': controllers must be a tuple of controller names, got 'jsc'"),
    (("reference=lambda t, p: 10.0 + 0 * t),)", "reference=10.0),)"),
     "tanks: scenario 'hold': reference must be a function y_ref(t, p), got float"),
    (("reference=lambda t, p: 10.0 + 0 * t),)",
      "reference=lambda t, p: 10.0 + 0 * t), " + HOLD + " reference=None))"),
     "tanks: scenario 'hold' is declared twice"),
])  # fmt: skip
def test_a_control_period_or_scenario_that_cannot_run_is_refused_by_name(
        capsys, tmp_path, declared, message):  # fmt: skip
    """Refused when the system is built, naming the class's line, instead of a traceback at
    the first run (a duration as a string) or a C that steps at another rate than the
    scenario's Python loop without a word."""
    if isinstance(declared, tuple):
        path = tanks_file(tmp_path, replace=declared)
    else:
        path = tanks_file(tmp_path, declared)
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1)
                if text.startswith("class Tanks"))  # fmt: skip
    code, _, err = run_cli(capsys, "list", path)
    assert code == 2 and err.strip() == f"jetgen: error: {path}:{line}: {message}"


def test_a_scenario_on_a_plant_the_system_does_not_make_is_refused_by_name(capsys, tmp_path):
    path = tanks_file(tmp_path, replace=("duration=2.0,", "duration=2.0, plant='rig',"))
    code, _, err = run_cli(capsys, "simulate", path, "--scenario", "hold")
    assert code == 2 and err.strip() == ("jetgen: error: tanks: scenario 'hold' runs on plant "
                                         "'rig', which tanks does not make; plants: model")
    path = tanks_file(tmp_path, DOMAIN + "    period = 0.005\n",
                      replace=("duration=2.0,", "duration=2.0, period=0.005,"))
    code, out, _ = run_cli(capsys, "simulate", path, "--scenario", "hold")  # both at 5 ms: runs
    assert code == 0 and "sampled h=0.005" in out
    # the C's own period written otherwise (0.1 * 0.1 is 0.010000000000000002) is that period
    path = tanks_file(tmp_path, DOMAIN,
                      replace=("duration=2.0,", "duration=2.0, period=0.1 * 0.1,"))
    code, out, _ = run_cli(capsys, "simulate", path, "--scenario", "hold")
    assert code == 0 and "sampled h=0.01" in out


@pytest.mark.parametrize("old, new, message", [
    ("return ca.vertcat(jet[0, 0], jet[1, 0], ca.atan2(jet[1, 1], jet[0, 1]))",
     "return ca.vertcat(jet[0, 0], jet[1, 0])",
     "car: phi_x returns 2x1, expected a column of 3 rows (x1, x2, x3)"),
    ("return ca.vertcat(speed, ca.atan(", "return ca.horzcat(speed, ca.atan(",
     "car: phi_u returns 1x2, expected a column of 2 rows (u1, u2)"),
    ("u[0] * ca.tan(u[1]) / p.L)", "u[0] * ca.tan(u[1]) / p.L, u[1])",
     "car: model returns 4x1, expected a column of 3 rows (x1, x2, x3)"),
    ("return x[0:2]", "return x[0:3]",
     "car: flat_output returns 3x1, expected a column of 2 rows (x1, x2)"),
    ("return x[0:2]", "return None",
     "car: flat_output returns NoneType, not a CasADi expression of 2 rows (x1, x2)"),
])  # fmt: skip
def test_a_map_of_the_wrong_size_is_refused_by_name_with_the_size_it_must_have(
        capsys, tmp_path, old, new, message):  # fmt: skip
    path = car_file(tmp_path, replace=(old, new))
    # Not the consistency check's finding: with it off, a map the run reads is refused alike
    # (the car's law reads neither phi_x nor phi_u: with the check off, their sizes do not
    # matter; the plant reads the model, the measured jet the flat output).
    read_by_the_run = "model" in message or "flat_output" in message
    for check in ([], ["--no-check"]) if read_by_the_run else ([],):
        code, _, err = run_cli(capsys, "simulate", path, *check, "--duration", "1")
        assert code == 2 and err.count("\n") == 1, err
        assert message in err and "Traceback" not in err


def test_a_map_given_as_a_list_of_rows_is_taken_as_its_column(capsys, tmp_path):
    path = car_file(tmp_path, replace=(
        "return ca.vertcat(jet[0, 0], jet[1, 0], ca.atan2(jet[1, 1], jet[0, 1]))",
        "return [jet[0, 0], jet[1, 0], ca.atan2(jet[1, 1], jet[0, 1])]"))
    assert run_cli(capsys, "simulate", path, "--duration", "1")[0] == 0


@pytest.mark.parametrize("name", ["../../escape", "my car", "", "3car", "car/jsc"])
def test_a_system_name_that_is_not_a_plain_name_is_refused_before_anything_is_written(
        capsys, tmp_path, monkeypatch, name):  # fmt: skip
    """The names become directories: generated/SYSTEM/CONTROLLER/VARIANT, never elsewhere."""
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path, replace=('name = "car"', f"name = {name!r}"))
    code, _, err = run_cli(capsys, "generate", path, "--variant", "double")
    assert code == 2 and err.count("\n") == 1
    assert ("not a plain name" in err) if name else ("has no name" in err)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["car.py"]
    assert not (tmp_path.parent / "escape").exists()


ADDED = 'Param("k1", -1.0,'


@pytest.mark.parametrize("replace, said", [
    (('states = ("x1", "x2", "x3")', 'states = ("x1", "x2", "for")'),
     "state 'for' is a word of C or C++"),  # a struct field no compiler takes
    (('states = ("x1", "x2", "x3")', 'states = ("x1", "int32_t", "x3")'),
     "state 'int32_t' is a word of C"),  # a type the header's <stdint.h> defines
    (('states = ("x1", "x2", "x3")', 'states = ("x1", "x2", "_x3")'),
     "state '_x3' is not a C identifier"),
    ((ADDED, 'Param("x3", 1.0, "a clash"), ' + ADDED),
     "parameter 'x3' is also the name of a state; rename one"),  # one fixed-point format
    ((ADDED, 'Param("u2", 1.0, "a clash"), ' + ADDED),
     "parameter 'u2' is also the name of an input; rename one"),
    ((ADDED, 'Param("x1_0", 1.0, "a clash"), ' + ADDED),
     "parameter x1_0 is the name of the initial value of state x1; rename it"),
    ((ADDED, 'Param("plant", 1.0, "a clash"), ' + ADDED),
     "parameter 'plant' is also the name of an option picking the simulated plant"),
    (('states = ("x1", "x2", "x3")', 'states = ("x1", "x2", "status")'),
     "state or input 'status' is the name of a column of the trajectories (t, status, e, "
     "y_ref)"),
    # a flat output that is no state is a signal of its own (a PVTOL's centre of oscillation,
    # drawn beside the states): named as an input it was not drawn at all
    (('outputs = ("x1", "x2")', 'outputs = ("x1", "u1")'),
     "flat output 'u1', no state, is also the name of an input; rename one"),
    (('outputs = ("x1", "x2")', 'outputs = ("x1", "L")'),
     "flat output 'L', no state, is also the name of a parameter; rename one"),
    (('outputs = ("x1", "x2")', 'outputs = ("e", "x2")'),
     "flat output 'e', no state, is also the name of a column of the trajectories"),
])  # fmt: skip
def test_a_name_the_c_cannot_hold_or_that_another_has_is_refused_with_its_line(
        capsys, tmp_path, replace, said):  # fmt: skip
    """Names become C struct fields and Q-format macros: a C keyword made C that cffi and
    the compilers refused after generate had written it; a parameter named as a state
    shared its fixed-point format (the motor's fixed C left its tolerance), and one named
    x1_0 was the initial value of x1 as well, without a word."""
    path = car_file(tmp_path, replace=replace)
    code, _, err = run_cli(capsys, "list", path)
    assert code == 2 and err.count("\n") == 1 and said in err, err
    assert re.search(r"car\.py:\d+: car: ", err), err


def test_a_parameter_named_as_a_controller_state_is_refused_when_it_is_built(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path, replace=(ADDED, 'Param("chi1", 1.0, "a clash"), ' + ADDED))
    code, _, err = run_cli(capsys, "generate", path, "--variant", "double")
    assert code == 2 and err.count("\n") == 1, err
    assert "car/jsc: controller state 'chi1' is named as the parameter chi1; rename one of " \
        "them" in err  # fmt: skip
    assert not (tmp_path / "generated").exists()


def test_a_controller_name_that_is_not_a_plain_name_is_refused(capsys, tmp_path):
    path = car_file(tmp_path, replace=('@controller("jsc"', '@controller("../jsc"'))
    code, _, err = run_cli(capsys, "list", path)
    assert code == 2 and "controller name '../jsc' is not a plain name" in err


def test_c_generated_before_the_law_changed_is_refused_with_the_command_that_refreshes_it(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path)
    assert run_cli(capsys, "generate", path, "--variant", "double")[0] == 0
    assert run_cli(capsys, "compare", path, "--variant", "double", "--duration", "2")[0] == 0
    # the author changes the law (the steering gain inside it), not a parameter
    path.write_text(path.read_text().replace("p.L * yaw_rate", "0.9 * p.L * yaw_rate"))
    code, _, err = run_cli(capsys, "compare", path, "--variant", "double", "--duration", "2")
    assert code == 2 and err.count("\n") == 1
    assert "stale" in err and "the controller changed" in err
    assert "jetgen generate car.py --controller jsc --variant double" in err
    for command in (["simulate", path, "--backend", "c-double"], ["sil", path],
                    ["count", path, "--variant", "double"]):
        code, _, err = run_cli(capsys, *command)
        assert code == 2 and "stale" in err, command


@pytest.mark.parametrize("variant, edit", [
    ("fixed", ('"x1": (-100.0, 100.0)', '"x1": (-1000.0, 1000.0)')),  # x1's format
    ("double", ('Param("L", 3.0,', 'Param("L", 2.5,')),  # in the scenarios' initializers
    # x3 no longer a binary angle (the step is the same graph): the old C ran 78.7 m off
    ("fixed", ("\n                          wraps=error.wraps)", ")")),
])  # fmt: skip
def test_c_generated_before_a_declaration_changed_is_refused_too(capsys, tmp_path, monkeypatch,
                                                                  variant, edit):  # fmt: skip
    """An edited range or default changes the C that generate writes, though not the law:
    the old C is stale as well (it was taken as current: the fingerprint held the law)."""
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path)
    assert run_cli(capsys, "generate", path, "--variant", variant)[0] == 0
    source = path.read_text()
    assert edit[0] in source
    path.write_text(source.replace(*edit))
    code, _, err = run_cli(capsys, "count", path, "--variant", variant, "--samples", "5")
    assert code == 2 and err.count("\n") == 1 and "stale" in err, err
    assert f"jetgen generate car.py --controller jsc --variant {variant}" in err


def test_compare_with_a_build_time_option_the_c_was_not_built_with_is_refused(capsys, tmp_path):
    root = tmp_path / "root"
    (root / "generated" / "overhead-crane").mkdir(parents=True)
    committed = Path(__file__).resolve().parents[1] / "generated" / "overhead-crane" / "jsc"
    shutil.copytree(committed, root / "generated" / "overhead-crane" / "jsc")  # t2=pd
    code, _, err = run_cli(capsys, "compare", "overhead-crane", "--scenario", "table5.1",
                           "--variant", "double", "--set", "t2=ff", "--root", root)  # fmt: skip
    assert code == 2
    assert "built with options 't1=simple t2=pd', this run asks for 't1=simple t2=ff'" in err
    assert "--set t1=simple --set t2=ff" in err and f"--root {root}" in err
    code, out, _ = run_cli(capsys, "generate", "overhead-crane", "--controller", "jsc",
                           "--variant", "double", "--set", "t2=ff", "--root", root)  # fmt: skip
    assert code == 0
    header = (root / "generated" / "overhead-crane" / "jsc" / "double" /
              "overhead_crane_jsc_double.h").read_text()  # fmt: skip
    assert '#define OVERHEAD_CRANE_JSC_DOUBLE_OPTIONS "t1=simple t2=ff"' in header
    code, out, _ = run_cli(capsys, "compare", "overhead-crane", "--scenario", "table5.1",
                           "--variant", "double", "--set", "t2=ff", "--root", root,
                           "--duration", "2")  # fmt: skip
    assert code == 0 and "OUTSIDE" not in out


def test_a_field_too_small_for_the_run_is_reported_by_name_with_its_first_time(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path)
    # a scheduled speed of at most 0.5 m/s for a circle driven at 1 m/s
    assert run_cli(capsys, "generate", path, "--variant", "fixed", "--range", "dx1=-0.5:0.5",
                   "--range", "dx2=-0.5:0.5")[0] == 0  # fmt: skip
    code, out, _ = run_cli(capsys, "simulate", path, "--scenario", "circle",
                           "--backend", "c-fixed", "--duration", "20")  # fmt: skip
    assert code == 0
    found = re.search(r"SATURATED at (\d+) of 2001 samples from t = ([0-9.]+) s", out)
    assert found, out
    assert int(found.group(1)) > 0 and 0.0 < float(found.group(2)) < 20.0
    # compare says which loop raised it, and when: the C's, at the same first time
    code, out, _ = run_cli(capsys, "compare", path, "--scenario", "circle", "--variant",
                           "fixed", "--duration", "20")  # fmt: skip
    assert f"  c-fixed: SATURATED at {found.group(1)} of 2001 samples from t = " \
        f"{found.group(2)} s" in out and "python: SATURATED" not in out, out  # fmt: skip
    # the same run in the declared ranges saturates nowhere
    assert run_cli(capsys, "generate", path, "--variant", "fixed")[0] == 0
    code, out, _ = run_cli(capsys, "simulate", path, "--scenario", "circle",
                           "--backend", "c-fixed", "--duration", "20")  # fmt: skip
    assert code == 0 and "SATURATED" not in out


def test_a_measurement_beyond_its_format_is_named_with_the_range_that_sizes_it(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """INPUT_RANGE says that some measurement was at the edge of its format, not which: the
    run names each field that was, with the value and time it first was, and the --range."""
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path)
    code, out, _ = run_cli(capsys, "generate", path, "--variant", "fixed", "--report")
    held = re.search(r"\n  x1_ref +int32_t +Q(\d+)\.\d+ ", out)
    assert code == 0 and held, out
    edge = 2.0 ** int(held.group(1))  # Q7.24: +-128, for the declared +-100
    # a circle of 150 m about the origin: x1_ref reaches 150 at t = 0; the car starts
    # heading at -pi, its binary angle's INT32_MIN (an angle, not an edge)
    code, out, _ = run_cli(capsys, "simulate", path, "--scenario", "circle", "--backend",
                           "c-fixed", "--duration", "1", "--set", "r_ref=150", "--set",
                           f"x3_0={-math.pi!r}")  # fmt: skip
    assert code == 0 and "INPUT_RANGE at 101 of 101 samples from t = 0.00 s" in out, out
    assert (f"INPUT_RANGE: x1_ref = 150 at t = 0.00 s is beyond its format's +-{edge:g}; "
            "generate --range x1_ref=LO:HI sizes it") in out, out
    assert "INPUT_RANGE: x2_ref" not in out  # x2_ref = 150 sin(0.1 t) stays within
    assert "INPUT_RANGE: x3" not in out
    # in lockstep the C runs beside the Python controller: its notes are the C loop's
    code, out, _ = run_cli(capsys, "compare", path, "--scenario", "circle", "--variant", "fixed",
                           "--duration", "1", "--set", "r_ref=150", "--lockstep")  # fmt: skip
    assert "  c-fixed: INPUT_RANGE: x1_ref = 150 at t = 0.00 s" in out, out
    code, out, _ = run_cli(capsys, "simulate", path, "--scenario", "circle", "--backend",
                           "c-fixed", "--duration", "1")  # fmt: skip
    assert code == 0 and "INPUT_RANGE" not in out
    # the time is the step's, counted also where a measurement was no number
    from jetgen import systems
    from jetgen.sil import CStep
    from jetgen.sim import prepare

    run = prepare(systems.load(str(path)), "jsc", "circle")
    step = CStep(run.controller, 0.01, "euler", run.values, "fixed", root=tmp_path)
    meas, ref = np.zeros(3), np.zeros(len(run.controller.reference_names))
    step.step(meas + np.nan, ref)
    step.step(meas, ref)
    ref[run.controller.reference_names.index("x1_ref")] = 150.0
    step.step(meas, ref)
    assert step.notes()[0].startswith("INPUT_RANGE: x1_ref = 150 at t = 0.02 s"), step.notes()


def test_a_misspelt_range_is_refused_by_name_before_anything_is_written(capsys, tmp_path,
                                                                       monkeypatch):  # fmt: skip
    """A range of a name that is no field would leave that field to what the scenarios
    reach: the car's dx2 written dy2 is one line, exit 2, and no generated/ directory."""
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path, replace=('"dx2": (-16.0, 16.0)', '"dy2": (-16.0, 16.0)'))
    code, _, err = run_cli(capsys, "generate", path)  # every variant: not double, float first
    assert code == 2 and "ranges of dy2: neither a field" in err and "dx2" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "generated").exists()
    # a state of another controller is a field too: the robot's DFL's gamma, declared, is no
    # error where jsc-direct is generated, and is the declared basis of DFL's field
    robot = tmp_path / "robot.py"
    robot.write_text("from jetgen.systems.unicycle import Unicycle\n\n\n"
                     "class Robot(Unicycle):\n"
                     "    name = 'robot'\n"
                     "    ranges = {**Unicycle.ranges, 'gamma': (-2.0, 2.0)}\n\n\n"
                     "SYSTEM = Robot\n")  # fmt: skip
    assert run_cli(capsys, "generate", robot, "--controller", "jsc-direct",
                   "--variant", "fixed")[0] == 0  # fmt: skip
    code, out, _ = run_cli(capsys, "generate", robot, "--controller", "dfl", "--variant",
                           "fixed", "--report")  # fmt: skip
    assert code == 0 and re.search(r"^\s*gamma .*\[-2, 2\].* declared", out, re.M), out


def test_a_refused_generate_of_every_variant_leaves_no_variant_behind(capsys, tmp_path,
                                                                      monkeypatch):  # fmt: skip
    """The --range names are known only once the fixed point is built, after double and
    float: every variant is rendered before one is written.  And a --range where no fixed
    variant is generated is refused, not dropped."""
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path)
    code, _, err = run_cli(capsys, "generate", path, "--controller", "jsc", "--range", "zz=-1:1")
    assert code == 2 and "--range zz: neither a field" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "generated").exists()
    code, _, err = run_cli(capsys, "generate", path, "--variant", "double", "--range",
                           "x1=-1:1")  # fmt: skip
    assert code == 2 and "--range sizes the fixed-point C only" in err
    assert not (tmp_path / "generated").exists()


def test_a_gain_beyond_its_fixed_point_field_is_refused_with_the_range_that_holds_it(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """Saturated, a gain of 500 would run as the largest its field holds: another
    controller, under status 0.  The C's wrapper refuses it by name, and the field declared
    wide enough takes it."""
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path)
    assert run_cli(capsys, "generate", path, "--variant", "fixed")[0] == 0
    args = ("compare", path, "--scenario", "parking", "--variant", "fixed", "--duration", "2")
    code, _, err = run_cli(capsys, *args, "--set", "kp=500")
    assert code == 2 and re.search(r"kp = 500 does not fit its fixed-point field \(int\d+_t "
                                   r"Q\d+\.\d+: \|kp\| < \d+\); .* --range kp=", err), err
    assert run_cli(capsys, *args, "--set", "kp=3")[0] == 0  # within the field: as before
    code, _, err = run_cli(capsys, *args, "--set", "kp=1e308")  # refused, not a traceback
    assert code == 2 and "kp = 1e+308 does not fit" in err, err
    # an initial state's field has its state's format: the --range named is the state's
    code, _, err = run_cli(capsys, *args, "--set", "chi1_0=1e6")
    assert code == 2 and "chi1_0 = 1e+06 does not fit" in err and "--range chi1=LO:HI" in err
    # a --range that does not hold a scenario's value: the header's initializer would
    # saturate it, so generate refuses, naming the scenario
    code, _, err = run_cli(capsys, "generate", path, "--variant", "fixed", "--range", "L=0:1")
    assert code == 2 and "car/jsc, scenario parking: L = 3 does not fit" in err, err
    assert run_cli(capsys, "generate", path, "--variant", "fixed", "--range", "kp=0:1000")[0] == 0
    code, _, err = run_cli(capsys, *args, "--set", "kp=500")
    assert code in (0, 1) and "does not fit" not in err


def test_the_sil_program_and_the_count_size_their_fields_as_the_generated_c_does(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """C generated with --range has other formats than the defaults: the SIL program and the
    counting firmware read them from the generated header (they took the defaults, and the
    SIL program saturated on every sample)."""
    monkeypatch.chdir(tmp_path)
    path = car_file(tmp_path)
    assert run_cli(capsys, "generate", path, "--variant", "fixed", "--range", "x1=-2000:2000",
                   "--range", "x2=-2000:2000")[0] == 0  # fmt: skip
    code, out, _ = run_cli(capsys, "sil", path, "--variant", "fixed", "--scenario", "parking")
    assert code == 0 and " ok" in out and "SATURATED" not in out, out
    from jetgen import systems
    from jetgen.codegen import built_ranges, describe

    system = systems.load(str(path))
    wide = describe(system, "jsc", "fixed", ranges=built_ranges(
        tmp_path / "generated" / "car" / "jsc" / "fixed", "car_jsc_fixed"))  # fmt: skip
    assert wide.fracs["x1"] < describe(system, "jsc", "fixed").fracs["x1"]


def test_a_system_whose_only_scenario_sees_a_root_at_zero_still_generates(capsys, tmp_path):
    """Table 4.1's double poles make the switching law's fast pole sqrt(k2^2 + 4 k1) = 0 on
    every sample: the root's format may not be finer than the root algorithm delivers."""
    path = tmp_path / "robot41.py"
    path.write_text(
        "from jetgen import Scenario\n"
        "from jetgen.systems.unicycle import TABLE_4_1, Unicycle\n\n\n"
        "class Robot41(Unicycle):\n"
        "    name = 'robot41'\n"
        "    scenarios = (Scenario('t41', 'Table 4.1 alone', TABLE_4_1, duration=5.0),)\n"
        "    fixed_claims = ()\n\n\n"
        "SYSTEM = Robot41\n"
    )
    code, _, err = run_cli(capsys, "generate", path, "--controller", "jsc-switching",
                           "--variant", "fixed", "--root", tmp_path)  # fmt: skip
    assert code == 0, err
    code, out, err = run_cli(capsys, "compare", path, "--controller", "jsc-switching",
                             "--variant", "fixed", "--root", tmp_path)  # fmt: skip
    assert code == 0 and "OUTSIDE" not in out, err + out


def test_the_recorded_ranges_are_kept_by_the_system_files_content_and_the_scenarios_values(
        tmp_path, monkeypatch):  # fmt: skip
    """A second generation reuses the recorded closed loops only while nothing they depend on
    changed: an edit of the system's file or another value records them again, and a system
    registered at run time is never cached (a test may change it in place)."""
    from jetgen import systems
    from jetgen.codegen.fixemit import _source_digest
    from jetgen.sim import prepare

    path = car_file(tmp_path)
    run = prepare(systems.load_file(str(path)), "jsc", "circle")
    first = _source_digest(run)
    assert first is not None and first == _source_digest(prepare(run.system, "jsc", "circle"))
    assert _source_digest(prepare(run.system, "jsc", "parking")) != first
    assert _source_digest(prepare(run.system, "jsc", "circle", {"k1": 2.0})) != first
    path.write_text(path.read_text() + "\n# an edit\n")
    assert _source_digest(prepare(systems.load_file(str(path)), "jsc", "circle")) != first

    class Shadow(type(run.system)):
        name = "car-shadow"

    for table in ("_classes", "_origins", "_instances"):  # a copy of the registry, for now
        monkeypatch.setattr(systems, table, dict(getattr(systems, table)))
    systems.register(Shadow)
    assert _source_digest(prepare(systems.get("car-shadow"), "jsc", "circle")) is None


def test_the_recordings_are_kept_where_jetgen_build_says_when_they_are_made(tmp_path,
                                                                         monkeypatch):  # fmt: skip
    """JETGEN_BUILD is read when a recording is kept, not when jetgen was imported."""
    import numpy as np

    from jetgen import systems
    from jetgen.codegen import fixemit
    from jetgen.sim import prepare

    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path / "elsewhere"))
    run = prepare(systems.load_file(str(car_file(tmp_path))), "jsc", "circle")
    fixemit._recorded(run, lambda: (np.ones(2), np.ones(3), np.ones(4)))
    kept = tmp_path / "elsewhere" / "ranges" / f"{fixemit._source_digest(run)}.npz"
    assert kept.is_file()


def test_a_damaged_recording_is_recorded_again(tmp_path, monkeypatch):
    import numpy as np

    from jetgen import systems
    from jetgen.codegen import fixemit
    from jetgen.sim import prepare

    monkeypatch.setattr(fixemit, "RECORDINGS", tmp_path / "ranges")
    run = prepare(systems.load_file(str(car_file(tmp_path))), "jsc", "circle")
    path = fixemit.RECORDINGS / f"{fixemit._source_digest(run)}.npz"
    fresh = (np.ones(2), np.ones(3), np.ones(4))
    for damage in (b"", b"PK\x03\x04 truncated"):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(damage)
        got = fixemit._recorded(run, lambda: fresh)
        assert [len(a) for a in got] == [2, 3, 4]
        # and kept: the next call reads it instead of recording
        again = fixemit._recorded(run, lambda: pytest.fail("recorded twice"))
        assert [len(a) for a in again] == [2, 3, 4]


PENDULUM = '''"""A torque-driven pendulum; flat output th, r = 1: w = th'."""
import casadi as ca

from jetgen import Chain, Controller, FlatSystem, JetScheduler, Param, Scenario, Scheduled
from jetgen import binomial_gains, controller


class Pendulum(FlatSystem):
    name = "pendulum"
    states = ("th", "w")
    inputs = ("tau",)
    outputs = ("th",)
    orders = (1,)
    ranges = {"th": (-8.0, 8.0), "dth": (-8.0, 8.0), "ddth": (-16.0, 16.0)}
    params = (Param("k", 4.0, "scheduler poles"), Param("kp", 30.0, "gain on w"),
              Param("g", 9.81, "gravity"))
    scenarios = (Scenario("swing", "a slow half turn", {"th_0": 0.0, "w_0": 0.0},
                          duration=3.0, reference=lambda t, p: AMPLITUDE * ca.sin(t)),)

    def model(self, x, u, p):
        return ca.vertcat(x[1], -p.g * ca.sin(x[0]) + u[0])

    def flat_output(self, x, p):
        return x[0]

    def phi_x(self, jet, p):
        return ca.vertcat(jet[0, 0], jet[0, 1])

    def phi_u(self, jet, p):
        return jet[0, 2] + p.g * ca.sin(jet[0, 0])

    @controller("jsc", "jet scheduler on th, P on w")
    def jsc(self, p, options):
        scheduler = JetScheduler(self.outputs, [Chain(1, 0, binomial_gains(p.k, 1))])
        sj = Scheduled(self, scheduler)
        return Controller(self, "jsc", sj.u_hat - p.kp * (self.x[1] - sj.x_hat[1]), scheduler)


SYSTEM = Pendulum
'''


@pytest.mark.parametrize("amplitude", ["0.1", "3.0"])
def test_a_state_the_declared_jets_give_holds_their_range_whatever_the_scenario_swings(
        capsys, tmp_path, amplitude):  # fmt: skip
    """The pendulum declares th and its derivatives, not its rate w; w = th' by phi_x, so w
    holds dth's declared range, proven by interval arithmetic through phi_x, in the same format
    for a swing of 0.1 rad as of 3 rad (recorded, it was sized by the swing: Q1.30 for the
    small one, and saturated beyond 2 rad/s in a longer run)."""
    path = tmp_path / "pendulum.py"
    path.write_text(PENDULUM.replace("AMPLITUDE", amplitude))
    code, out, _ = run_cli(capsys, "generate", path, "--variant", "fixed", "--report",
                           "--root", tmp_path)  # fmt: skip
    assert code == 0
    row = next(line.split() for line in out.splitlines() if line.split()[:1] == ["w"])
    assert row[2:] == ["Q4.27", "[-8,", "8]", row[5], "proven"], row


@pytest.mark.parametrize("case", ["heading through atan2", "angle through asin"])
def test_a_state_phi_x_gives_only_up_to_a_branch_is_not_bounded_by_it(capsys, tmp_path,
                                                                      case):  # fmt: skip
    """The car's heading x3 = atan2(dy2, dy1) is the principal value: the real heading winds
    on (13.6 rad on the circle), so a controller that does not read it modulo 2 pi (no
    ``wraps``) must not have it proven in [-pi, pi] - it saturated and the car left the
    circle (e 20 m).  A flat output y = sin(th) gives th = asin(y), which interval arithmetic
    has no rule for: the system generates as before (it was refused), th recorded, and its
    rate w = y' / sqrt(1 - y^2) proven from y's and y''s declared ranges."""
    if case == "heading through atan2":
        path = car_file(tmp_path, replace=("\n                          wraps=error.wraps)",
                                           ")"))  # fmt: skip
        state, extra = "x3", ["--scenario", "circle"]
    else:
        text = (PENDULUM.replace("AMPLITUDE", "0.5")
                .replace("return x[0]", "return ca.sin(x[0])")
                .replace("return ca.vertcat(jet[0, 0], jet[0, 1])",
                         "return ca.vertcat(ca.asin(jet[0, 0]), "
                         "jet[0, 1] / ca.sqrt(1 - jet[0, 0]**2))")
                .replace('outputs = ("th",)', 'outputs = ("y",)')
                .replace('ranges = {"th": (-8.0, 8.0), "dth": (-8.0, 8.0), "ddth": (-16.0, 16.0)}',
                         'ranges = {"y": (-0.9, 0.9), "dy": (-8.0, 8.0)}')
                .replace("return jet[0, 2] + p.g * ca.sin(jet[0, 0])",
                         "return jet.d(jet[0, 1] / ca.sqrt(1 - jet[0, 0]**2)) + p.g * jet[0, 0]")
                .replace("ca.sin(t)", "ca.sin(t) * 0.5"))  # fmt: skip
        path = tmp_path / "sinp.py"
        path.write_text(text)
        state, extra = "th", []
    code, out, err = run_cli(capsys, "generate", path, "--variant", "fixed", "--report",
                             "--root", tmp_path)  # fmt: skip
    assert code == 0, err
    row = next(line.split() for line in out.splitlines() if line.split()[:1] == [state])
    assert row[-1] == "recorded", row
    if case == "angle through asin":
        rate = next(line.split() for line in out.splitlines() if line.split()[:1] == ["w"])
        assert rate[-1] == "proven", rate
    if case == "heading through atan2":
        code, out, _ = run_cli(capsys, "compare", path, "--variant", "fixed", "--root",
                               tmp_path, *extra)  # fmt: skip
        assert code == 0 and "OUTSIDE" not in out, out


SHAFT = (Path(__file__).resolve().parents[1] / "examples" / "shaft.py").read_text()
WHOLE = ('angles=("th",))', "angles=())")  # the scheduler reads the angle whole


def test_a_shaft_follows_a_reference_that_winds_far_beyond_its_scenario_in_fixed_point(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """A shaft turning at 10 rad/s for 10 minutes: 6000 rad, where its scenario winds 100.
    An angle output the scheduler reads modulo 2 pi makes the angle and its reference binary
    angles in fixed point, and the fixed C follows Python for the whole run, every value in
    its format.  Read whole, both leave their formats at 512 rad (the scenario's 100, x4, to
    a power of two), which the C reports (INPUT_RANGE; a controller without limits or status
    bits of its own had no status column, and the SIL program said nothing); saturated alike,
    their difference happens to stay right.  (An omnidirectional robot's trial spinning for
    an hour: 7.9e-7 rad/s from Python; the difference of the two angles, sized by its
    recording where both pass pi in one sample, first made the fixed emitter fail on 2 pi
    times a floor proven 0.)"""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "shaft.py").write_text(SHAFT)
    assert run_cli(capsys, "generate", "shaft.py", "--variant", "fixed")[0] == 0
    header = (tmp_path / "generated/shaft/jsc/fixed/shaft_jsc_fixed.h").read_text()
    assert "Binary angles (Q_NAME 32): th, th_ref hold" in header
    assert "int32_t th_ref; /* reference jet, any angle: a binary angle */" in header
    code, out, _ = run_cli(capsys, "sil", "shaft.py", "--variant", "fixed", "--duration", "600")
    assert code == 0 and re.search(r"turn c-fixed: .* \(tol 1e-03\) ok\n$", out), out
    (tmp_path / "shaft.py").write_text(edited(SHAFT, [WHOLE]))
    code, out, _ = run_cli(capsys, "generate", "shaft.py", "--variant", "fixed")
    assert code == 0 and out.endswith(
        "saturate: tau (declare a limit); th, th_ref (angles the scheduler reads whole: "
        "JetScheduler(..., "
        "angles=('th',)) reads them modulo 2 pi)\n"), out  # fmt: skip
    code, out, _ = run_cli(capsys, "sil", "shaft.py", "--variant", "fixed", "--duration", "600")
    assert code == 0 and re.search(r"\n  INPUT_RANGE at \d+ of 60001 samples from t = 51\.2\d s\n",
                                   out), out  # fmt: skip


def test_the_scheduler_takes_the_short_way_to_an_angle_reference(capsys, tmp_path, monkeypatch):
    """Three turns and 0.1 rad from its reference, the shaft turns back 0.1 rad, not 18.95."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "shaft.py").write_text(SHAFT)
    (tmp_path / "whole.py").write_text(edited(SHAFT, [WHOLE]))
    start = 6 * math.pi + 0.1
    for name, end in (("shaft.py", 6 * math.pi), ("whole.py", 0.0)):
        code, out, _ = run_cli(capsys, "simulate", name, "--set", "W=0", "--set",
                               f"th_0={start!r}")  # fmt: skip
        final = float(re.search(r"t=10 s: th=(\S+),", out).group(1))
        assert code == 0 and abs(final - end) < 1e-3, (name, out)
        gap = float(re.search(r", e=(\S+)\n", out).group(1))  # on its reference, a turn off
        assert gap < 1e-3, out


WRAPS_X3 = ("wraps=error.wraps)", 'wraps=("x3",))')
NO_COUNTER = ("HeadingError(self.x[2], heading)", "HeadingError(self.x[2], heading, counter=False)")


@pytest.mark.parametrize("edits, message", [
    ([WRAPS_X3], None),  # the car's own law, periodic in x3: accepted
    ([WRAPS_X3, NO_COUNTER],
     "car/jsc: the law is not 2 pi-periodic in x3, which it wraps (a binary angle in fixed "
     "point): u2 is "),
    ([("wraps=error.wraps)", 'wraps=("x3", "x1"))')],
     "car/jsc: the law is not 2 pi-periodic in x1, which it wraps"),
    ([("wraps=error.wraps)", 'wraps=("x9",))')],
     "car/jsc: wraps x9: neither a state nor the reference of a flat output"),
    ([("wraps=error.wraps)", 'wraps="x3")')], "car/jsc: wraps is a tuple of names, got 'x3'"),
    ([("Chain(1, 0, [p.k3, p.k4])])", "Chain(1, 0, [p.k3, p.k4])], angles=('x3',))")],
     "the scheduler's angles 'x3' are no flat output; outputs: x1, x2"),
])  # fmt: skip
def test_a_field_the_law_wraps_is_one_it_reads_modulo_2_pi(capsys, tmp_path, edits, message):
    """The fixed C reads a wrapped field as a binary angle: a law that reads it otherwise
    (the heading error without its counters, or a position) is refused when it is built,
    with what moved; --no-check builds it as it is."""
    path = tmp_path / "car.py"
    path.write_text(edited(CAR.read_text(), edits))
    code, _, err = run_cli(capsys, "generate", path, "--variant", "double", "--root", tmp_path)
    if message is None:
        assert code == 0, err
        return
    assert code == 2 and err.startswith(f"jetgen: error: {message}"), err
    assert err.count("\n") == 1
    if "periodic" in message:
        assert run_cli(capsys, "generate", path, "--variant", "double", "--root", tmp_path,
                       "--no-check")[0] == 0  # fmt: skip


SPRING = [("return ca.vertcat(x[1], u[0] / p.J)",
           "return ca.vertcat(x[1], (u[0] - 0.5 * x[0]) / p.J)"),
          ("return p.J * jet[0, 2]", "return p.J * jet[0, 2] + 0.5 * jet[0, 0]")]
ONLY_SLOW = ("u = sj.u_hat - p.kd * (self.x[1] - sj.x_hat[1])",
             "u = sj.u_hat - p.kd * (self.x[1] - sj.x_hat[1]) "
             "+ ca.if_else(ca.fabs(self.x[1]) < 0.5, 0.1 * self.x[0], 0)")
DECLARED = ("return Controller(self, \"jsc\", u, scheduler)",
            "return Controller(self, \"jsc\", u, scheduler, wraps=(\"th\",))")
SPRING_GAIN = [("Param(\"W\", 10.0, \"reference rate\"))",
                "Param(\"W\", 10.0, \"reference rate\"), Param(\"ks\", 0.0, \"spring\"))"),
               ("return ca.vertcat(x[1], u[0] / p.J)",
                "return ca.vertcat(x[1], (u[0] - p.ks * x[0]) / p.J)"),
               ("return p.J * jet[0, 2]", "return p.J * jet[0, 2] + p.ks * jet[0, 0]")]


def test_an_angle_output_the_law_reads_whole_elsewhere_keeps_its_range(capsys, tmp_path,
                                                                       monkeypatch):  # fmt: skip
    """A shaft on a torsional spring: the scheduler reads th - th_ref modulo 2 pi, but the
    spring's torque reads th whole; th stays a field of its range (only th_ref is a binary
    angle), and nothing is refused: the wrap was the scheduler's proposal, not the law's."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "shaft.py").write_text(edited(SHAFT, SPRING))
    code, out, _ = run_cli(capsys, "generate", "shaft.py", "--variant", "fixed")
    assert code == 0 and "\n  th: read whole by the law beside the scheduler's wrap of the " \
        "error (not 2 pi-periodic in it): held in its range, not as a binary angle\n" in out, out
    header = (tmp_path / "generated/shaft/jsc/fixed/shaft_jsc_fixed.h").read_text()
    assert "Binary angles (Q_NAME 32): th_ref hold" in header
    assert "int32_t th; /* measured */" in header
    code, out, _ = run_cli(capsys, "compare", "shaft.py", "--variant", "fixed")
    assert code == 0 and re.search(r"\n  th +max .* ok\n", out), out


ONLY_FAST = (ONLY_SLOW[0],
             ONLY_SLOW[1].replace("ca.fabs(self.x[1]) < 0.5", "ca.fabs(self.x[1]) > 3"))
FLAG = [("Param(\"W\", 10.0, \"reference rate\"))",
         "Param(\"W\", 10.0, \"reference rate\"), Param(\"on\", 0.0, \"a flag\"))"),
        (ONLY_SLOW[0], ONLY_SLOW[0] + " + ca.if_else(p.on > 0.5, 0.1 * self.x[0], 0)")]


@pytest.mark.parametrize("edits, name", [
    ([ONLY_SLOW, DECLARED], "the law reads th whole below 0.5 rad/s"),
    ([ONLY_FAST, DECLARED], "above 3 rad/s, within w's declared +-50"),
    ([*SPRING_GAIN, DECLARED], "the spring's gain is 0 by default"),
    ([*FLAG, DECLARED], "where a flag, 0 by default, is set"),
])  # fmt: skip
def test_a_law_that_reads_a_wrapped_angle_whole_anywhere_is_refused(capsys, tmp_path, edits, name):
    """A law periodic in th except in a part of its states, or except at its parameters'
    defaults, is refused too: the check draws states, parameters around their values and
    every option's choices, and two differing points of 64 refuse."""
    path = tmp_path / "shaft.py"
    path.write_text(edited(SHAFT, edits))
    assert run_cli(capsys, "list", path)[0] == 0  # the file itself is sound
    code, _, err = run_cli(capsys, "generate", path, "--variant", "double", "--root", tmp_path)
    assert code == 2 and err.startswith("jetgen: error: shaft/jsc: the law is not 2 pi-periodic "
                                        "in th, which it wraps"), (name, err)


def test_a_continuous_loop_whose_state_leaves_the_plants_domain_is_named_by_the_state(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """A law finite for any level (0.01 sin h) drains the tank below empty, where the plant's
    sqrt(h) is no number: the level is named, not the command it made non-finite."""
    monkeypatch.chdir(tmp_path)
    text = edited(ONE_TANK, [("return Controller(self, \"jsc\", Scheduled(self, scheduler).u_hat, "
                              "scheduler)",
                              "return Controller(self, \"jsc\", 0.01 * ca.sin(self.x[0]), "
                              "scheduler)")])  # fmt: skip
    (tmp_path / "tank.py").write_text(text)
    code, _, err = run_cli(capsys, "simulate", "tank.py", "--no-check", "--duration", "40")
    assert code == 2 and re.fullmatch(r"jetgen: error: the closed loop diverged: h is not finite "
                                      r"from t = \S+ s\n", err), err


def test_a_float_controller_is_recorded_with_its_angle_references_principal(tmp_path):
    """count and bench step the float C on recorded inputs: a wrapped reference is given to it
    as its principal value, as the header asks and the loops give it."""
    from jetgen import systems
    from jetgen.sim import prepare, record_inputs

    (tmp_path / "shaft.py").write_text(SHAFT)
    run = prepare(systems.load(str(tmp_path / "shaft.py")), "jsc", "turn")
    X, R, _ = record_inputs(run, 1001, "float")
    at = run.controller.reference_names.index("th_ref")
    assert np.max(np.abs(R[:, at])) <= math.pi and np.max(np.abs(X[:, 0])) <= math.pi
    X, R, _ = record_inputs(run, 1001, "double")
    assert np.max(R[:, at]) > 99.0


def test_a_range_as_wide_as_a_double_holds_is_drawn_from_by_the_periodicity_check(capsys,
                                                                                  tmp_path):
    """The check draws the car's states over their declared ranges: x1 declared +-1e308
    (a range whose width is no double) ran into numpy's OverflowError, a traceback for every
    command that builds the controller."""
    path = car_file(tmp_path, replace=(RANGES, '"x1": (-1e308, 1e308), '))
    code, _, err = run_cli(capsys, "simulate", path, "--scenario", "parking", "--duration", "1")
    assert code == 0, err
