# make lint (issue 12): cppcheck and gcc -fanalyzer on src/, sim/ and
# firmware_sim/; any finding fails. Suppressions, each with its reason:
#   variableScope       cppcheck's style advice to declare a variable in
#                       an inner block; STYLE.md's C99 declares at the top
#                       of a function, and moving them is churn, not safety.
#   missingIncludeSystem cppcheck is not given the system headers (it
#                       needs none to check our code, and parsing glibc's
#                       would only slow it down).
# No finding is suppressed inline: grep for cppcheck-suppress to audit.

CPPCHECK       ?= cppcheck
LINT_SRC        = $(LIB_SRC) $(SIM_SRC) $(FWSIM_SRC)
CPPCHECK_FLAGS  = --std=c99 --enable=warning,style,performance,portability \
                  --inline-suppr --error-exitcode=1 --quiet -Iinclude -Isrc -Isim -Ifirmware_sim \
                  --suppress=variableScope --suppress=missingIncludeSystem
# gcc's static analyser (-fanalyzer: leaks, double frees, NULL and
# out-of-bounds dereferences, uninitialised reads along every path),
# one translation unit at a time, with the build's warnings.
ANALYZER_FLAGS  = $(WARN) -O1 -fanalyzer -Werror -D_POSIX_C_SOURCE=200809L

.PHONY: lint lint-cppcheck lint-analyzer

lint-cppcheck:
	@command -v $(CPPCHECK) >/dev/null || { echo "$(CPPCHECK) not found" \
	    "(Debian: apt-get install cppcheck)"; exit 1; }
	$(CPPCHECK) $(CPPCHECK_FLAGS) $(LINT_SRC)

lint-analyzer:
	@for f in $(LINT_SRC); do \
	    gcc $(CPPFLAGS) -Isim -Ifirmware_sim $(ANALYZER_FLAGS) -c $$f -o /dev/null || exit 1; \
	done
	@echo "gcc -fanalyzer: $(words $(LINT_SRC)) files clean"

lint: lint-cppcheck lint-analyzer ## cppcheck and gcc -fanalyzer on src/, sim/ and firmware_sim/
