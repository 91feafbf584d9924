"""The board on a serial port: the virtual UNO of `lnoc board` (the simulated chip with the UNO's
bootloader, UART0 on a pty, the model's plant behind the I/O map's peripherals) and the upload of
`lnoc flash` (avrdude through the bootloader, on the virtual UNO or a real one).

    ihex.py        Intel hex files: read, checked, placed
    bootloader.py  the UNO's bootloader image (Debian's optiboot; rebuilt from its source when the
                   shipped hex does not fit the boot section)
    virtual.py     start and stop the virtual UNO (the PIL harness's --boot mode, host_tools/pil/pil.c)
    upload.py      build when needed, check the image against the application section, avrdude
"""
