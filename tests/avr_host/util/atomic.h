/* Host stand-in for <util/atomic.h>: nothing interrupts the host test, so a block is a block. */
#ifndef LNOC_AVR_HOST_ATOMIC_H
#define LNOC_AVR_HOST_ATOMIC_H
#define ATOMIC_RESTORESTATE 0
#define ATOMIC_BLOCK(type) for (int atomic_once_ = 1; atomic_once_; atomic_once_ = 0)
#endif
