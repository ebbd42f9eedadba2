#include "semihost.h"

int sh_call(int op, const void *arg)
{
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void sh_write(const char *text) { (void)sh_call(0x04, text); }

void sh_write_u32(uint32_t value)
{
    char buf[11];
    int i = 10;
    buf[i] = 0;
    do {
        buf[--i] = (char)('0' + value % 10u);
        value /= 10u;
    } while (value && i > 0);
    sh_write(&buf[i]);
}

void sh_exit(int code)
{
    uint32_t block[2] = {0x20026u, (uint32_t)code}; /* ADP_Stopped_ApplicationExit */
    (void)sh_call(0x20, block);
    for (;;) {
    }
}

void systick_start(void)
{
    *(volatile uint32_t *)0xE000E014u = 0x00FFFFFFu; /* RVR */
    *(volatile uint32_t *)0xE000E018u = 0u;          /* CVR */
    *(volatile uint32_t *)0xE000E010u = 5u;          /* CSR: enable, core clock */
}
