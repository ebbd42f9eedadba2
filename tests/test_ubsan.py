"""No undefined behaviour in the fixed-point C: every shipped fixed controller under UBSan
(gcc -fsanitize=undefined, recovery off), stepped on random int32 measurements over the whole
range of their fields, with each scenario's parameters and every choice of every run-time
option, re-initialized now and then.  (Issue 14 saw the negation of INT32_MIN in join16, from
mul16u_sat called outside its domain, on unicycle/jsc-direct with psi = difference: a branch
no scenario reaches.)"""

import itertools
import subprocess
from pathlib import Path

import pytest

from jetgen import systems
from jetgen.codegen import all_targets, default_out, prefix_of
from jetgen.controller import identifier
from jetgen.flatsys import controller_scenarios

ROOT = Path(__file__).resolve().parents[1]
STEPS = 4000  # per scenario and option choice: `make test`'s short pass
SANITIZE = ["-fsanitize=undefined,signed-integer-overflow,shift", "-fno-sanitize-recover=all"]


def harness(system, controller: str, steps: int) -> str:
    ctrl = system.build_controller(controller)
    prefix = prefix_of(system, controller, "fixed")
    P = prefix.upper()
    header = (default_out(system.name, controller, "fixed", ROOT) / f"{prefix}.h").read_text()
    runtime = [o for o in system.options if o.runtime and o.name in ctrl.param_names]
    cases = []
    for sc in controller_scenarios(system, controller):
        for choice in itertools.product(*(range(len(o.choices)) for o in runtime)):
            sets = "".join(
                f"p.{o.name} = ({'int16_t' if f'int16_t {o.name};' in header else 'int32_t'})"
                f"({k} << {P}_Q_{o.name}); " for o, k in zip(runtime, choice, strict=True))
            cases.append(f"{{ {prefix}_params_t p = {P}_PARAMS_{identifier(sc.name).upper()}; "
                         f"{sets}run(&p); }}")
    # every third field over the whole int32 range, the others at random magnitudes
    fields = "\n".join(
        f"        m.{n} = (int32_t)next();" if k % 3 == 0 else
        f"        m.{n} = (int32_t)next() >> (int)(next() % 31u);"
        for k, n in enumerate([*system.states, *ctrl.reference_names]))
    return f'''#include <stdint.h>
#include <stdio.h>
#include "{prefix}.h"
#include "{prefix}_scenarios.h"
static uint32_t seed = 12345u;
static uint32_t next(void) /* xorshift32 */
{{
    seed ^= seed << 13;
    seed ^= seed >> 17;
    seed ^= seed << 5;
    return seed;
}}
static long steps = 0;
static void run({prefix}_params_t *p)
{{
    {prefix}_state_t s;
    {prefix}_measurement_t m;
    {prefix}_output_t out;
    long k;
    (void){prefix}_init(&s, p);
    for (k = 0; k < {steps}L; ++k) {{
{fields}
        (void){prefix}_step(&s, p, &m, &out);
        if (k % 997 == 996) (void){prefix}_init(&s, p);
        ++steps;
    }}
}}
int main(void) {{ {" ".join(cases)} printf("%ld\\n", steps); return 0; }}
'''


@pytest.mark.parametrize("system_name, controller", sorted(
    {(s, c) for s, c, v in all_targets() if v == "fixed"}))  # fmt: skip
def test_the_fixed_c_has_no_undefined_behaviour_on_any_input(system_name, controller, tmp_path):
    system = systems.get(system_name)
    gen = default_out(system_name, controller, "fixed", ROOT)
    main = tmp_path / "main.c"
    main.write_text(harness(system, controller, STEPS))
    binary = tmp_path / "fuzz"
    # No -g: UBSan's report names file, line and column from its own data, and debug
    # information would double the build of a crane's step.
    subprocess.run(["gcc", "-std=c99", "-O1", *SANITIZE, f"-I{gen}", str(main),
                    str(gen / f"{prefix_of(system, controller, 'fixed')}.c"), "-o", str(binary)],
                   check=True)  # fmt: skip
    ran = subprocess.run([str(binary)], capture_output=True, text=True)
    report = (ran.stderr.strip().splitlines() or [""])[0]
    assert ran.returncode == 0, report
    assert int(ran.stdout) >= STEPS  # it ran, on every case
