#!/bin/sh
# size.sh ELF FLASH_BYTES RAM_BYTES LIMIT_PERCENT: print flash and RAM use; fail above the limit.
set -eu
elf=$1 flash_total=$2 ram_total=$3 limit=$4
avr-size -A "$elf" | awk -v elf="$(basename "$elf")" -v ft="$flash_total" -v rt="$ram_total" -v limit="$limit" '
	$1 == ".text" || $1 == ".data" { flash += $2 }
	$1 == ".data" || $1 == ".bss" || $1 == ".noinit" { ram += $2 }
	END {
		fp = 100 * flash / ft; rp = 100 * ram / rt
		printf "%-18s flash %6d of %6d bytes (%4.1f %%)   RAM %5d of %5d bytes (%4.1f %%)\n", elf, flash, ft, fp, ram, rt, rp
		if (fp > limit || rp > limit) { printf "%s: above %d %% of the chip\n", elf, limit; exit 1 }
	}'
