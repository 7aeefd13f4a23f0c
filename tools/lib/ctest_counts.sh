# Sourced by tools/run-tests, tools/run-oldest and tools/run-aarch64: adds a ctest run's counts
# to the caller's passed, failed and failed_stages.
# ctest's closing line "NN% tests passed, F tests failed out of T" gives the stage's counts.
count_ctest() {  # stage-name log-file
  local line total bad
  line=$(grep -E '^[0-9]+% tests passed, [0-9]+ tests? failed out of [0-9]+' "$2" | tail -n1 || true)
  if [ -z "$line" ]; then
    failed=$((failed + 1))
    failed_stages+=("$1 (ctest did not finish)")
    return
  fi
  total=$(sed -E 's/.* out of ([0-9]+).*/\1/' <<<"$line")
  bad=$(sed -E 's/.*passed, ([0-9]+) tests? failed.*/\1/' <<<"$line")
  passed=$((passed + total - bad))
  failed=$((failed + bad))
  [ "$bad" -eq 0 ] || failed_stages+=("$1 ($bad of $total tests)")
}
