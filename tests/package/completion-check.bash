# Part of check-package.sh: the installed bash completion, loaded by bash-completion the way an
# interactive shell loads it, completes pickcell's subcommands and options and the other
# programs' options. Prints what it checked; exits 1 on the first wrong completion.
# shellcheck disable=SC1091
source /usr/share/bash-completion/bash_completion

# Completes the command line "$1" (the cursor at its end) and prints the candidates.
complete_line() {
    local line=$1
    read -r -a COMP_WORDS <<<"$line"
    [[ $line == *" " ]] && COMP_WORDS+=("")
    COMP_CWORD=$((${#COMP_WORDS[@]} - 1))
    COMP_LINE=$line
    COMP_POINT=${#line}
    COMPREPLY=()
    local program=${COMP_WORDS[0]}
    # What bash does on the first TAB: load the completion for the command, then call it.
    __load_completion "$program" || { echo "no completion loaded for $program"; exit 1; }
    local function
    function=$(complete -p "$program" | sed -n 's/.*-F \([^ ]*\).*/\1/p')
    "$function" "$program" "${COMP_WORDS[COMP_CWORD]}" "${COMP_WORDS[COMP_CWORD - 1]}"
    printf '%s\n' "${COMPREPLY[@]}"
}

expect() {
    local line=$1 word=$2
    if ! complete_line "$line" | grep -qx -- "$word"; then
        echo "'$line<TAB>' does not offer '$word'; it offers: $(complete_line "$line" | tr '\n' ' ')"
        exit 1
    fi
    echo "'$line' -> $word"
}

expect "pickcell " calibrate
expect "pickcell ve" verify
expect "pickcell help " plan
expect "pickcell calibrate --" --out
expect "pickcell verify /tmp --max-p" --max-position-mm
expect "pickcelld --" --check
expect "pickcell-sim-plc --" --config
expect "pickcell-camera-probe --" --help
expect "pickcell-synth --" --version
# An option's FILE value completes file names.
expect "pickcelld --config /etc/pickcell/pickcelld.y" /etc/pickcell/pickcelld.yaml
