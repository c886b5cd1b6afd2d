/*
 * pil_vec.h - the PIL vector format (README.md in this directory documents it in full).
 *
 * A vector file is a header followed by records; an output file likewise.  All fields are
 * little-endian; every record is
 *     uint8_t op; uint8_t reserved (0); uint16_t payload_bytes; uint32_t word[payload_bytes / 4]
 * Input records carry the arguments of one call of the firmware's public API (op = PIL_OP_*),
 * output records (same op) every value that call returned or changed.  Signed values are
 * stored as their two's complement uint32.
 */
#ifndef PIL_VEC_H
#define PIL_VEC_H

#include <stdint.h>

#define PIL_VEC_MAGIC_IN "PILV"
#define PIL_VEC_MAGIC_OUT "PILO"
#define PIL_VEC_VERSION 2U
#define PIL_VEC_MAX_WORDS 32U

/* Operations (the table in replay.c gives their argument and result words). */
#define PIL_OP_ECU_INIT 0x01U
#define PIL_OP_ECU_RESET 0x02U
#define PIL_OP_ECU_STEP 0x03U
#define PIL_OP_CAN_INIT 0x10U
#define PIL_OP_CAN_RX 0x11U
#define PIL_OP_CAN_NOTE_RELEASE 0x12U
#define PIL_OP_CAN_SENSORS 0x13U
#define PIL_OP_CAN_PACK_VALVE 0x14U
#define PIL_OP_CAN_PACK_STATUS1 0x15U
#define PIL_OP_CAN_PACK_STATUS2 0x16U
#define PIL_OP_CAN_COUNTERS 0x17U
#define PIL_OP_CAN_SET_SENSOR_COUNTER 0x18U

/* Exit codes of the programs reading vector files (PIL_EXIT_IO = 2 is pil_io.h's). */
#define PIL_EXIT_OK 0
#define PIL_EXIT_BAD_HEADER 3 /* not a vector file of this version */
#define PIL_EXIT_BAD_OP 4     /* unknown op */
#define PIL_EXIT_BAD_LEN 5    /* payload length not the op's */
#define PIL_EXIT_TRUNCATED 6  /* file ends inside a record */

typedef struct {
    uint8_t op;
    uint8_t n;                         /* payload words */
    uint32_t w[PIL_VEC_MAX_WORDS];
} pil_rec_t;

/* Check the 8-byte file header of the input; 0 or PIL_EXIT_BAD_HEADER / _TRUNCATED. */
int pil_vec_read_header(void);
/* Write the 8-byte output header; 0 or -1. */
int pil_vec_write_header(void);

/** Both headers of a replaying program: check the input's, write the output's.
 *  @return 0, the read error of pil_vec_read_header(), or PIL_EXIT_IO. */
int pil_vec_begin(void);
/* Next input record: 1 read, 0 end of file, or -PIL_EXIT_* on a malformed record. */
int pil_vec_next(pil_rec_t *r);
/* Append one output record of n words; 0 or -1. */
int pil_vec_emit(uint8_t op, const uint32_t *w, uint32_t n);

/* Little-endian bytes <-> word (byte-order independent). */
uint32_t pil_le32(const uint8_t b[4]);
void pil_put_le32(uint8_t b[4], uint32_t v);

#endif /* PIL_VEC_H */
