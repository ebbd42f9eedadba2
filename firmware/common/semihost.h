/* ARM semihosting (bkpt 0xab) and SysTick-based instruction counting under QEMU -icount. */
#ifndef JETGEN_SEMIHOST_H
#define JETGEN_SEMIHOST_H

#include <stdint.h>

int sh_call(int op, const void *arg);  /* the semihosting trap: bkpt 0xab, r0 = op, r1 = arg */
void sh_write(const char *text);       /* SYS_WRITE0: text to QEMU's stderr */
void sh_write_u32(uint32_t value);     /* decimal */
void sh_exit(int code);                /* SYS_EXIT_EXTENDED: QEMU's exit status */

/* SysTick from the core clock, reload 0xFFFFFF, counting down. */
void systick_start(void);
static inline uint32_t systick_now(void) { return *(volatile uint32_t *)0xE000E018u; }

/* Instructions between two reads t0, then t1, less the cost of a read (empty ticks).
 * The counter is 24 bits wide and counts down, so the elapsed ticks are (t0 - t1) mod 2^24:
 * exact across one reload, that is for spans below 2^24 ticks (1,024,000 instructions).
 * Under -icount shift=10 an instruction is 16.384 = 2048/125 ticks; rounded to nearest,
 * and ticks * 125 stays below 2^32 for every 24-bit span. */
static inline uint32_t systick_instructions(uint32_t t0, uint32_t t1, uint32_t empty)
{
    uint32_t ticks = ((t0 - t1) & 0x00FFFFFFu) - empty;
    return (ticks * 125u + 1024u) / 2048u;
}

#endif
