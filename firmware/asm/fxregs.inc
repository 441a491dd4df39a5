; Register map of the fixed-point routines (access bank, little-endian: byte 0 = LSB).
; Operand A is also the result of in-place operations; R holds multiply products.
        cblock  0x000
        A0, A1, A2, A3, A4, A5, A6, A7      ; operand A / in-place result (64 bits for asr64)
        B0, B1, B2, B3                      ; operand B
        R0, R1, R2, R3, R4, R5, R6, R7      ; products
        CNT                                 ; shift count / loop counter
        DSIGN                               ; divide: bit 7 = quotient sign
        DFLAGS                              ; divide: bit 0 saturated, bit 1 divide by zero
        D0, D1                              ; sin: table difference
        P0, P1, P2                          ; sin: interpolation product
        TMP                                 ; saturation: operand sign test
        endc

DFLAG_SAT       equ     0
DFLAG_DIV0      equ     1
