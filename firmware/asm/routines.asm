; Fixed-point routines of the rig firmware, PIC18F452, hand-written for cycle counting.
; Include after fxregs.inc and fxmacros.inc; assemble with `gpasm -p p18f452`.
; Calling convention: operands in A0.. (LSB first) and B0.., result in A (add/sub/shift/narrow)
; or R (multiply, sin). Cycle counts in costs.py include CALL (2) and RETURN (2).

; call/return overhead
nullfn:
        return

        ADDWRAP_ROUTINE 1
        ADDWRAP_ROUTINE 2
        ADDWRAP_ROUTINE 3
        ADDWRAP_ROUTINE 4
        SUBWRAP_ROUTINE 1
        SUBWRAP_ROUTINE 2
        SUBWRAP_ROUTINE 3
        SUBWRAP_ROUTINE 4
        ADDSAT_ROUTINE 1
        ADDSAT_ROUTINE 2
        ADDSAT_ROUTINE 3
        ADDSAT_ROUTINE 4
        SUBSAT_ROUTINE 1
        SUBSAT_ROUTINE 2
        SUBSAT_ROUTINE 3
        SUBSAT_ROUTINE 4
        ASR_ROUTINE 1
        ASR_ROUTINE 2
        ASR_ROUTINE 3
        ASR_ROUTINE 4
        ASR_ROUTINE 8
        NARROW_ROUTINE 2, 1
        NARROW_ROUTINE 3, 1
        NARROW_ROUTINE 3, 2
        NARROW_ROUTINE 4, 1
        NARROW_ROUTINE 4, 2
        NARROW_ROUTINE 4, 3
        NARROW_ROUTINE 8, 1
        NARROW_ROUTINE 8, 2
        NARROW_ROUTINE 8, 3
        NARROW_ROUTINE 8, 4

; neg_sat<8n>: A = -A, saturating -min to max. Only 0 and min keep their sign under negation, so
; "negative before and after" means min (sign test rather than OV, see ADDSAT_ROUTINE).
NEGSAT_ROUTINE macro n
neg_sat#v(n*8):
        movf    A0+n-1, W, A
        movwf   TMP, A
        NEGN    A0, n
        movf    A0+n-1, W, A
        andwf   TMP, W, A
        btfss   WREG, 7, A
        bra     neg_sat#v(n*8)_done
        SETMAX  n
neg_sat#v(n*8)_done:
        return
        endm
        NEGSAT_ROUTINE 1
        NEGSAT_ROUTINE 2
        NEGSAT_ROUTINE 3
        NEGSAT_ROUTINE 4

; mul16s: R3:R0 = A1:A0 * B1:B0, signed 16x16 -> 32 on the 8x8 hardware multiplier.
; Unsigned partial products, then subtract the other operand << 16 for each negative operand.
mul16s:
        MDIAG   0
        MDIAG   1
        MACC    0, 1, 4
        MACC    1, 0, 4
        btfss   B1, 7, A
        bra     mul16s_a
        movf    A0, W, A
        subwf   R2, F, A
        movf    A1, W, A
        subwfb  R3, F, A
mul16s_a:
        btfss   A1, 7, A
        bra     mul16s_done
        movf    B0, W, A
        subwf   R2, F, A
        movf    B1, W, A
        subwfb  R3, F, A
mul16s_done:
        return

; mul32lo: R3:R0 = low 32 bits of A3:A0 * B3:B0 (C `long * long`, same for signed/unsigned)
mul32lo:
        MDIAG   0
        MDIAG   1
        MACC    0, 1, 4
        MACC    1, 0, 4
        MACC    0, 2, 4
        MACC    2, 0, 4
        MACC    0, 3, 4
        MACC    3, 0, 4
        MACC    1, 2, 4
        MACC    2, 1, 4
        return

; mul32s: R7:R0 = A3:A0 * B3:B0, signed 32x32 -> 64
mul32s:
        MDIAG   0
        MDIAG   1
        MDIAG   2
        MDIAG   3
        MACC    0, 1, 8
        MACC    1, 0, 8
        MACC    0, 2, 8
        MACC    2, 0, 8
        MACC    0, 3, 8
        MACC    3, 0, 8
        MACC    1, 2, 8
        MACC    2, 1, 8
        MACC    1, 3, 8
        MACC    3, 1, 8
        MACC    2, 3, 8
        MACC    3, 2, 8
        btfss   B3, 7, A
        bra     mul32s_a
        movf    A0, W, A
        subwf   R4, F, A
        movf    A1, W, A
        subwfb  R5, F, A
        movf    A2, W, A
        subwfb  R6, F, A
        movf    A3, W, A
        subwfb  R7, F, A
mul32s_a:
        btfss   A3, 7, A
        bra     mul32s_done
        movf    B0, W, A
        subwf   R4, F, A
        movf    B1, W, A
        subwfb  R5, F, A
        movf    B2, W, A
        subwfb  R6, F, A
        movf    B3, W, A
        subwfb  R7, F, A
mul32s_done:
        return

; div32s16: A1:A0 = A3:A0 / B1:B0, signed, truncated toward zero, saturated to int16.
; B = 0: result = max for A >= 0, min for A < 0, DFLAGS.DIV0 set; saturation sets DFLAGS.SAT.
; Unsigned restoring division of |A| by |B|, 16 steps; |A| >> 16 >= |B| means the quotient
; needs more than 16 bits (saturate before looping). Remainder < |B| <= 0x8000 never carries out.
div32s16:
        clrf    DFLAGS, A
        movf    A3, W, A
        xorwf   B1, W, A
        movwf   DSIGN, A
        btfss   A3, 7, A
        bra     div_absb
        NEGN    A0, 4
div_absb:
        btfss   B1, 7, A
        bra     div_zero
        NEGN    B0, 2
div_zero:
        movf    B0, W, A
        iorwf   B1, W, A
        bz      div_div0
        movf    B0, W, A
        subwf   A2, W, A
        movf    B1, W, A
        subwfb  A3, W, A
        bc      div_sat
        movlw   d'16'
        movwf   CNT, A
div_loop:
        bcf     STATUS, C, A
        rlcf    A0, F, A
        rlcf    A1, F, A
        rlcf    A2, F, A
        rlcf    A3, F, A
        movf    B0, W, A
        subwf   A2, W, A
        movf    B1, W, A
        subwfb  A3, W, A
        bnc     div_next
        movf    B0, W, A
        subwf   A2, F, A
        movf    B1, W, A
        subwfb  A3, F, A
        bsf     A0, 0, A
div_next:
        decfsz  CNT, F, A
        bra     div_loop
        btfsc   DSIGN, 7, A
        bra     div_neg
        btfsc   A1, 7, A
        bra     div_sat_max
        return
div_neg:
        movlw   0x80
        cpfslt  A1, A
        bra     div_neg_hi
        NEGN    A0, 2
        return
div_neg_hi:
        cpfseq  A1, A
        bra     div_sat_min
        tstfsz  A0, A
        bra     div_sat_min
        return
div_div0:
        bsf     DFLAGS, DFLAG_DIV0, A
        btfsc   DSIGN, 7, A
        bra     div_min
        bra     div_max
div_sat:
        btfsc   DSIGN, 7, A
        bra     div_sat_min
div_sat_max:
        bsf     DFLAGS, DFLAG_SAT, A
div_max:
        setf    A0, A
        movlw   0x7F
        movwf   A1, A
        return
div_sat_min:
        bsf     DFLAGS, DFLAG_SAT, A
div_min:
        clrf    A0, A
        movlw   0x80
        movwf   A1, A
        return

; cos16 / sin16: R1:R0 = sin(2*pi*A1:A0/65536) in Q1.14, 256-entry table + guard entry,
; linear interpolation on the low byte: y = T[i] + ((T[i+1]-T[i]) * f + 128) >> 8.
; cos16 adds a quarter turn and falls through into sin16.
cos16:
        movlw   0x40
        addwf   A1, F, A
sin16:
        clrf    TBLPTRU, A
        movlw   high(SINTAB)
        btfsc   A1, 7, A
        addlw   1
        movwf   TBLPTRH, A
        bcf     STATUS, C, A
        rlcf    A1, W, A
        movwf   TBLPTRL, A
        tblrd*+
        movff   TABLAT, R0
        tblrd*+
        movff   TABLAT, R1
        tblrd*+
        movff   TABLAT, D0
        tblrd*+
        movff   TABLAT, D1
        movf    R0, W, A
        subwf   D0, F, A
        movf    R1, W, A
        subwfb  D1, F, A
        clrf    P2, A
        movf    A0, W, A
        mulwf   D0, A
        movff   PRODL, P0
        movff   PRODH, P1
        mulwf   D1, A
        movf    PRODL, W, A
        addwf   P1, F, A
        movf    PRODH, W, A
        addwfc  P2, F, A
        movf    A0, W, A
        btfsc   D1, 7, A
        subwf   P2, F, A
        movlw   0x80
        addwf   P0, F, A
        movlw   0
        addwfc  P1, F, A
        addwfc  P2, F, A
        movf    P1, W, A
        addwf   R0, F, A
        movf    P2, W, A
        addwfc  R1, F, A
        return
