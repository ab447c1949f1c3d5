/* Minimal ARM semihosting (bkpt 0xAB) for programs run under QEMU with -semihosting-config enable=on. */
#ifndef HF_SEMIHOST_H
#define HF_SEMIHOST_H

#include <stdint.h>

void sh_write0(const char *text);              /* SYS_WRITE0: a NUL-terminated string to the host */
void sh_exit(int code) __attribute__((noreturn)); /* SYS_EXIT: QEMU exits 0 for code 0, 1 otherwise */
/* Append "xxxxxxxx" (8 lowercase hex digits of v) at *cursor and advance it. */
void sh_hex32(char **cursor, uint32_t v);

#endif
