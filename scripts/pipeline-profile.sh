#!/bin/sh
# Prints the variables of one pipeline profile, a column of configs/pipeline/profiles.tsv, as
# NAME:=VALUE lines (Makefile.pipeline evaluates each one). A `-` cell is left out. Exits 2, naming
# the profiles there are, when the table has no column PROFILE.
#   scripts/pipeline-profile.sh PROFILE
table="$(dirname "$0")/../configs/pipeline/profiles.tsv"
exec awk -v profile="$1" -v table="configs/pipeline/profiles.tsv" '
  /^#/ || NF == 0 { next }
  !column {
    for (i = 2; i <= NF; i++) {
      if ($i == profile) column = i
      names = names (i > 2 ? ", " : "") $i
    }
    if (!column) {
      printf "PROFILE=%s: no such profile in %s (%s)\n", profile, table, names > "/dev/stderr"
      exit 2
    }
    next
  }
  $column != "-" { print $1 ":=" $column }
' "$table"
