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

#endif
