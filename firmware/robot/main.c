/* Fouzy III firmware: the 100 Hz jet-scheduling loop on a Cortex-M0 without FPU.
 * The controller is jetgen's fixed-point unicycle/jsc (integer arithmetic only); each period
 * reads the measurement through the HAL, steps the controller and writes the command.
 * SysTick, clocked by the core, is read around the step: under QEMU -icount shift=10 one
 * instruction is 16.384 ticks, so the HAL receives the step's exact instruction count. */
#include <stdint.h>

#include "hal.h"
#include "semihost.h"
#include "unicycle_jsc_fixed.h"
#include "unicycle_jsc_fixed_scenarios.h"

#ifndef SCENARIO_PARAMS
#define SCENARIO_PARAMS UNICYCLE_JSC_FIXED_PARAMS_TABLE4_9
#endif

int main(void)
{
    static unicycle_jsc_fixed_params_t params = SCENARIO_PARAMS;
    static unicycle_jsc_fixed_state_t state;
    static unicycle_jsc_fixed_measurement_t m;
    static unicycle_jsc_fixed_output_t out;
    uint32_t t0, t1, empty;
    int status;
    systick_start();
    t0 = systick_now();
    t1 = systick_now();
    empty = t0 - t1;
    if (unicycle_jsc_fixed_init(&state, &params) != 0) sh_exit(3);
    while (hal_read_measurement(&m)) {
        t0 = systick_now();
        status = unicycle_jsc_fixed_step(&state, &params, &m, &out);
        t1 = systick_now();
        hal_write_command(&out, status, systick_instructions(t0, t1, empty));
        hal_wait_period();
    }
    sh_exit(0);
    return 0;
}
