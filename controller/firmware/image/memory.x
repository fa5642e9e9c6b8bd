/* MPS2 AN386 (Cortex-M4F) as qemu-system-arm emulates it: 4 MB of code memory at 0 and 4 MB
   of data memory at 0x2000_0000. The image declares the size of a mid-range Cortex-M4F part
   (512 KB flash, 128 KB RAM) so that an image that would not fit one fails to link. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 512K
  RAM : ORIGIN = 0x20000000, LENGTH = 128K
}
