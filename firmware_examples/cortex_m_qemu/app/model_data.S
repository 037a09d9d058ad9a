/* The model file and two camera frames linked into the image as constant
   data (flash): RBD_MODEL_FILE, RBD_FRAME0_FILE and RBD_FRAME1_FILE are the
   paths of tests/golden/models/test.int8.rbdm and tests/golden/frames/, set
   by the build. */
#define STR2(x) #x
#define STR(x) STR2(x)

  .section .rodata.rbd_model_data, "a"
  .balign 8
  .global rbd_model_bytes
rbd_model_bytes:
  .incbin STR(RBD_MODEL_FILE)
rbd_model_end:
  .balign 4
  .global rbd_model_size
rbd_model_size:
  .long rbd_model_end - rbd_model_bytes

  .balign 4
  .global rbd_frame0
rbd_frame0:
  .incbin STR(RBD_FRAME0_FILE)
  .balign 4
  .global rbd_frame1
rbd_frame1:
  .incbin STR(RBD_FRAME1_FILE)
