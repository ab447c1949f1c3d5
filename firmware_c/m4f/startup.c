/* Bare-metal start-up for the QEMU mps2-an386 test programs: vector table, reset, semihosting. */
#include <stdint.h>
#include <string.h>

#include "semihost.h"

extern uint32_t _stack_top, _data_load, _data_start, _data_end, _bss_start, _bss_end;
int main(void);
void hf_reset_handler(void);
static void fault_handler(void);

/* Initial SP, reset and the fault vectors (a fault ends the run with a non-zero exit). */
__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(uintptr_t)&_stack_top, hf_reset_handler, fault_handler, fault_handler,
    fault_handler, fault_handler, fault_handler, 0, 0, 0, 0, fault_handler, fault_handler, 0,
    fault_handler, fault_handler,
};

static uint32_t semihost(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void sh_write0(const char *text) { (void)semihost(0x04u, text); }

void sh_exit(int code)
{
    /* ADP_Stopped_ApplicationExit means success; any other reason makes QEMU exit with status 1. */
    (void)semihost(0x18u, (const void *)(uintptr_t)(code == 0 ? 0x20026u : 0x20024u));
    for (;;) {
    }
}

void sh_hex32(char **cursor, uint32_t v)
{
    int i;
    for (i = 7; i >= 0; --i) {
        *(*cursor)++ = "0123456789abcdef"[(v >> (4 * i)) & 0xFu];
    }
}

int sh_open(const char *path)
{
    const uint32_t args[3] = {(uint32_t)(uintptr_t)path, 1u /* "rb" */, (uint32_t)strlen(path)};
    return (int)semihost(0x01u, args);
}

uint32_t sh_read(int handle, void *buf, uint32_t n)
{
    const uint32_t args[3] = {(uint32_t)handle, (uint32_t)(uintptr_t)buf, n};
    return semihost(0x06u, args);
}

void sh_close(int handle)
{
    const uint32_t args[1] = {(uint32_t)handle};
    (void)semihost(0x02u, args);
}

static void fault_handler(void)
{
    sh_write0("FAULT\n");
    sh_exit(1);
}

void hf_reset_handler(void)
{
    /* Enable CP10/CP11 (the FPU) before any float instruction runs. */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    memcpy(&_data_start, &_data_load, (size_t)((char *)&_data_end - (char *)&_data_start));
    memset(&_bss_start, 0, (size_t)((char *)&_bss_end - (char *)&_bss_start));
    sh_exit(main());
}
