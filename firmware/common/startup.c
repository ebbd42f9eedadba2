/* Bare-metal start for the Cortex-M0 of QEMU's microbit: vector table, reset handler. */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
extern int main(void);
void reset_handler(void);
void default_handler(void);

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&_estack), /* initial stack pointer */
    reset_handler,              /* reset */
    default_handler,            /* NMI */
    default_handler,            /* hard fault */
    0, 0, 0, 0, 0, 0, 0,        /* reserved */
    default_handler,            /* SVCall */
    0, 0,                       /* reserved */
    default_handler,            /* PendSV */
    default_handler,            /* SysTick: polled, not used as an interrupt */
};

void reset_handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss; ++dst) *dst = 0;
    (void)main();
    for (;;) {
    }
}

void default_handler(void)
{
    for (;;) {
    }
}
