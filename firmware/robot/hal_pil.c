/* HAL over semihosting for lockstep PIL: the host writes one binary record of int32 fields
 * (little endian, in the order of the measurement struct) per period on QEMU's standard
 * input; the firmware answers with one text line "u1 u2 status instructions" on stderr. */
#include "hal.h"
#include "semihost.h"

static int console = -1;

int hal_read_measurement(unicycle_jsc_fixed_measurement_t *m)
{
    uint8_t *dst = (uint8_t *)m;
    uint32_t size = (uint32_t)sizeof *m, done = 0u, args[3];
    int left;
    if (console < 0) {
        args[0] = (uint32_t)":tt";
        args[1] = 0u; /* "r" */
        args[2] = 3u;
        console = sh_call(0x01, args); /* SYS_OPEN */
    }
    while (done < size) {
        args[0] = (uint32_t)console;
        args[1] = (uint32_t)(dst + done);
        args[2] = size - done;
        left = sh_call(0x06, args); /* SYS_READ: returns the bytes not read */
        if (left < 0 || (uint32_t)left == size - done) return 0; /* end of input */
        done += size - done - (uint32_t)left;
    }
    return 1;
}

static void write_i32(int32_t v)
{
    if (v < 0) {
        sh_write("-");
        sh_write_u32((uint32_t)(-(v + 1)) + 1u);
    } else {
        sh_write_u32((uint32_t)v);
    }
}

void hal_write_command(const unicycle_jsc_fixed_output_t *u, int status, uint32_t instructions)
{
    write_i32(u->u1);
    sh_write(" ");
    write_i32(u->u2);
    sh_write(" ");
    write_i32(status);
    sh_write(" ");
    sh_write_u32(instructions);
    sh_write("\n");
}

void hal_wait_period(void)
{
}
