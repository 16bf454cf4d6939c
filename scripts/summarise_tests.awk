# Summarises the output of `cargo test` (read from the log given as the argument): one line per
# test binary that ran tests (name, kind, counts, time), the names of the failed tests and the
# output of their failures, and a last line with the totals. Binaries that ran no tests are
# left out. Portable awk (mawk, gawk, busybox).
#
#   awk -f scripts/summarise_tests.awk cargo-test.log

/^ +Running / {
    path = $NF
    gsub(/[()]/, "", path)
    sub(/.*\//, "", path)
    sub(/-[0-9a-f]+$/, "", path)
    kind = $2
    for (i = 3; i < NF; i++) kind = kind " " $i
    name = path
    in_failures = 0
    next
}
/^ +Doc-tests / {
    name = $2
    kind = "doc-tests"
    in_failures = 0
    next
}
/^running [0-9]+ tests?$/ { ran = $2; next }
/^test .* \.\.\. FAILED$/ {
    sub(/^test /, "")
    sub(/ \.\.\. FAILED$/, "")
    failed_names = failed_names "  FAILED " name ": " $0 "\n"
    next
}
/^failures:$/ {
    in_failures = 1
}
/^test result: / {
    in_failures = 0
    passed = 0; failed = 0; ignored = 0; time = ""
    for (i = 1; i <= NF; i++) {
        if ($i ~ /^passed;?$/) passed = $(i - 1)
        if ($i ~ /^failed;?$/) failed = $(i - 1)
        if ($i ~ /^ignored;?$/) ignored = $(i - 1)
        if ($i == "in") time = $(i + 1)
    }
    total_passed += passed; total_failed += failed; total_ignored += ignored
    if (ran > 0 || failed > 0) {
        binaries++
        extra = ""
        if (failed > 0) extra = extra ", " failed " FAILED"
        if (ignored > 0) extra = extra ", " ignored " ignored"
        printf "  %-24s %-26s %5d passed%s (%s)\n", name, kind, passed, extra, time
    }
    ran = 0
    next
}
in_failures { failure_text = failure_text $0 "\n" }

END {
    if (failed_names != "") printf "\n%s", failed_names
    if (failure_text != "") printf "\n%s", failure_text
    printf "\nrust tests: %d passed, %d failed, %d ignored, in %d test binaries\n", \
        total_passed, total_failed, total_ignored, binaries
}
