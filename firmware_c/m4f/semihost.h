/* Minimal ARM semihosting (bkpt 0xAB) for programs run under QEMU with -semihosting-config enable=on. */
#ifndef HF_SEMIHOST_H
#define HF_SEMIHOST_H

#include <stdint.h>

void sh_write0(const char *text);              /* SYS_WRITE0: a NUL-terminated string to the host */
void sh_exit(int code) __attribute__((noreturn)); /* SYS_EXIT: QEMU exits 0 for code 0, 1 otherwise */
/* Append "xxxxxxxx" (8 lowercase hex digits of v) at *cursor and advance it. */
void sh_hex32(char **cursor, uint32_t v);
/* SYS_OPEN for reading in binary ("rb"): a host file's handle, or -1. */
int sh_open(const char *path);
/* SYS_READ: n bytes of the file into buf; 0 when all were read, else how many were not (end of file). */
uint32_t sh_read(int handle, void *buf, uint32_t n);
/* SYS_CLOSE. */
void sh_close(int handle);

#endif
