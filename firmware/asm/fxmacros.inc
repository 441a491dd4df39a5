; Macros that generate the routines for each byte count (n = width / 8).
; Every routine is a subroutine: operands in A (and B), result in A or R, ends in RETURN.

; A += B over n bytes (flags: C, OV of the top byte)
ADDN    macro   n
        local   k
k = 0
        while k < n
        movf    B0+k, W, A
        if k == 0
        addwf   A0+k, F, A
        else
        addwfc  A0+k, F, A
        endif
k = k + 1
        endw
        endm

; A -= B over n bytes
SUBN    macro   n
        local   k
k = 0
        while k < n
        movf    B0+k, W, A
        if k == 0
        subwf   A0+k, F, A
        else
        subwfb  A0+k, F, A
        endif
k = k + 1
        endw
        endm

; A = most positive n-byte value
SETMAX  macro   n
        local   k
k = 0
        while k < n - 1
        setf    A0+k, A
k = k + 1
        endw
        movlw   0x7F
        movwf   A0+n-1, A
        endm

; A = most negative n-byte value
SETMIN  macro   n
        local   k
k = 0
        while k < n - 1
        clrf    A0+k, A
k = k + 1
        endw
        movlw   0x80
        movwf   A0+n-1, A
        endm

; A = -A over n bytes (two's complement)
NEGN    macro   base, n
        local   k
k = 0
        while k < n
        comf    base+k, F, A
k = k + 1
        endw
        incf    base, F, A
        movlw   0
k = 1
        while k < n
        addwfc  base+k, F, A
k = k + 1
        endw
        endm

; add_wrap<8n>: A = A + B (wraps)
ADDWRAP_ROUTINE macro n
add_wrap#v(n*8):
        ADDN    n
        return
        endm

; sub_wrap<8n>: A = A - B (wraps)
SUBWRAP_ROUTINE macro n
sub_wrap#v(n*8):
        SUBN    n
        return
        endm

; add_sat<8n>: A = sat(A + B). Overflow needs equal operand signs and a result of the other sign;
; then B's sign picks the limit. Detected from sign bits, not OV: gpsim 0.31 sets OV wrongly after
; ADDWF/ADDWFC (SUBWF/SUBWFB are right), and the sign test is correct on silicon too.
ADDSAT_ROUTINE macro n
add_sat#v(n*8):
        movf    A0+n-1, W, A
        xorwf   B0+n-1, W, A
        movwf   TMP, A
        ADDN    n
        btfsc   TMP, 7, A
        bra     add_sat#v(n*8)_done
        movf    A0+n-1, W, A
        xorwf   B0+n-1, W, A
        btfss   WREG, 7, A
        bra     add_sat#v(n*8)_done
        btfsc   B0+n-1, 7, A
        bra     add_sat#v(n*8)_min
        SETMAX  n
        return
add_sat#v(n*8)_min:
        SETMIN  n
add_sat#v(n*8)_done:
        return
        endm

; sub_sat<8n>: A = sat(A - B). On overflow B's sign is opposite to the true result's.
SUBSAT_ROUTINE macro n
sub_sat#v(n*8):
        SUBN    n
        bnov    sub_sat#v(n*8)_done
        btfss   B0+n-1, 7, A
        bra     sub_sat#v(n*8)_min
        SETMAX  n
        return
sub_sat#v(n*8)_min:
        SETMIN  n
sub_sat#v(n*8)_done:
        return
        endm

; asr<8n>: A >>= CNT (arithmetic, CNT < 8n). Whole bytes first (move down, sign-fill), then
; single bits. The 1-byte version has only the bit loop.
ASR_ROUTINE macro n
        local   k
asr#v(n*8):
        if n > 1
        movlw   8
asr#v(n*8)_byte:
        cpfslt  CNT, A
        bra     asr#v(n*8)_bstep
        bra     asr#v(n*8)_bits
asr#v(n*8)_bstep:
k = 0
        while k < n - 1
        movff   A0+k+1, A0+k
k = k + 1
        endw
        clrf    A0+n-1, A
        btfsc   A0+n-2, 7, A
        setf    A0+n-1, A
        subwf   CNT, F, A
        bra     asr#v(n*8)_byte
        endif
asr#v(n*8)_bits:
        movf    CNT, F, A
        bz      asr#v(n*8)_done
asr#v(n*8)_loop:
        rlcf    A0+n-1, W, A
k = n - 1
        while k >= 0
        rrcf    A0+k, F, A
k = k - 1
        endw
        decfsz  CNT, F, A
        bra     asr#v(n*8)_loop
asr#v(n*8)_done:
        return
        endm

; sat<8n>to<8m>: narrow A from n to m bytes, saturating. Fits iff every dropped byte equals the
; sign extension of byte m-1.
NARROW_ROUTINE macro n, m
        local   k
sat#v(n*8)to#v(m*8):
        movlw   0
        btfsc   A0+m-1, 7, A
        movlw   0xFF
k = m
        while k < n
        cpfseq  A0+k, A
        bra     sat#v(n*8)to#v(m*8)_sat
k = k + 1
        endw
        return
sat#v(n*8)to#v(m*8)_sat:
        btfsc   A0+n-1, 7, A
        bra     sat#v(n*8)to#v(m*8)_min
        SETMAX  m
        return
sat#v(n*8)to#v(m*8)_min:
        SETMIN  m
        return
        endm

; R += A[i] * B[j] << 8(i+j), carry propagated up to byte top-1
MACC    macro   i, j, top
        local   k
        movf    A0+i, W, A
        mulwf   B0+j, A
        movf    PRODL, W, A
        addwf   R0+i+j, F, A
        if i + j + 1 < top
        movf    PRODH, W, A
        addwfc  R0+i+j+1, F, A
        movlw   0
k = i + j + 2
        while k < top
        addwfc  R0+k, F, A
k = k + 1
        endw
        endif
        endm

; R[2i+1:2i] = A[i] * B[i] (initialises the diagonal of the product)
MDIAG   macro   i
        movf    A0+i, W, A
        mulwf   B0+i, A
        movff   PRODL, R0+2*i
        movff   PRODH, R0+2*i+1
        endm
