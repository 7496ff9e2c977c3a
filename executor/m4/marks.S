/* marks.S -- the marker functions the instruction-counting plugin watches
 * (executor/m4/insn_count.c): 64 functions 4 bytes apart from vsa_m4_marks,
 * each only a return. Marker 2r begins region r, marker 2r + 1 ends it. */
    .syntax unified
    .thumb
    .section .text.vsa_m4_marks, "ax", %progbits
    .balign 4
    .global vsa_m4_marks
    .type vsa_m4_marks, %function
vsa_m4_marks:
    .rept 64
    bx lr
    nop
    .endr
    .size vsa_m4_marks, . - vsa_m4_marks
