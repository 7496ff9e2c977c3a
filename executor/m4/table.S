/* table.S -- the lookup table the image runs, in flash (.rodata), as the bytes
 * of the file VSA_M4_TABLE names (a format version 2 table, TABLE_FORMAT.md). */
    .section .rodata.vsa_m4_table, "a", %progbits
    .balign 4
    .global vsa_m4_table
vsa_m4_table:
    .incbin VSA_M4_TABLE
    .global vsa_m4_table_end
vsa_m4_table_end:
#if defined(__linux__) && defined(__ELF__)
    /* the host build: the table needs no executable stack */
    .section .note.GNU-stack, "", %progbits
#endif
