/* The HAL seam of the robot firmware: where measurements come from, where commands go.
 * hal_pil.c implements it over semihosting for processor-in-the-loop runs under QEMU; a
 * board port implements it with the encoders' odometry and the wheel velocity loop. */
#ifndef ROBOT_HAL_H
#define ROBOT_HAL_H

#include <stdint.h>

#include "unicycle_jsc_fixed.h"

/* Block until the next period's measurement (odometry, reference jets); 0 when there is none. */
int hal_read_measurement(unicycle_jsc_fixed_measurement_t *m);

/* Hand the command (u1, u2) to the wheel loop, with the step's status and its cost in
 * instructions. */
void hal_write_command(const unicycle_jsc_fixed_output_t *u, int status, uint32_t instructions);

/* Wait for the next 10 ms tick (real time); returns at once in lockstep PIL. */
void hal_wait_period(void);

#endif
