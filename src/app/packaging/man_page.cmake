# Build-time script: the man page of one program, by help2man from its --help and --version
# (io/command_line lays the help out the way help2man reads it), gzipped for the package.
#   cmake -DPROGRAM=path -DNAME=pickcell -DSUMMARY="..." -DHELP2MAN=... -DOUT=x.1.gz -P man_page.cmake
# For a program with subcommands (a "Commands:" list in its help) every subcommand's --help is
# added as a section of the same page, so `man pickcell` documents `pickcell calibrate --out`.
cmake_minimum_required(VERSION 3.25)
foreach(var PROGRAM NAME SUMMARY HELP2MAN OUT)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "man_page.cmake: -D${var}= is required")
  endif()
endforeach()

# help2man turns a failing --help into a page saying so: check both first, with the reason.
function(run_or_fail out_var)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0 OR out STREQUAL "")
    string(REPLACE ";" " " command "${ARGN}")
    message(FATAL_ERROR "man page ${NAME}(1): '${command}' exited ${rc} with no help on stdout "
                        "(help2man needs --help and --version to print to stdout and exit 0): "
                        "${err}")
  endif()
  set(${out_var} "${out}" PARENT_SCOPE)
endfunction()

run_or_fail(help "${PROGRAM}" --help)
run_or_fail(version "${PROGRAM}" --version)

# Text as roff in no-fill mode: backslashes escaped, no line taken for a request (. ') or, by
# help2man, for a section or pattern of the include file ([ /).
function(as_roff text out_var)
  string(REPLACE "\\" "\\e" text "${text}")
  string(REGEX REPLACE "(^|\n)([.'[/])" "\\1\\\\&\\2" text "${text}")
  set(${out_var} "${text}" PARENT_SCOPE)
endfunction()

get_filename_component(work "${OUT}" DIRECTORY)
set(include_file "${work}/${NAME}.h2m")
set(include "")
string(FIND "${help}" "\nCommands:\n" at)
if(NOT at EQUAL -1)
  string(SUBSTRING "${help}" ${at} -1 commands)
  string(REGEX REPLACE "^\nCommands:\n" "" commands "${commands}")
  string(REGEX REPLACE "\n\n.*" "" commands "${commands}")
  string(REPLACE "\n" ";" lines "${commands}")
  foreach(line IN LISTS lines)
    if(line MATCHES "^  ([a-z][a-z0-9-]*)" AND NOT CMAKE_MATCH_1 STREQUAL "help")
      set(command "${CMAKE_MATCH_1}")
      run_or_fail(command_help "${PROGRAM}" ${command} --help)
      as_roff("${command_help}" command_help)
      string(APPEND include ".SS \"${NAME} ${command}\"\n.nf\n${command_help}.fi\n")
    endif()
  endforeach()
  if(include STREQUAL "")
    message(FATAL_ERROR "man page ${NAME}(1): no subcommand found under 'Commands:' in --help")
  endif()
  set(include "[COMMAND HELP]\nThe --help of every command, as the program prints it.\n${include}")
endif()
string(APPEND include "[SEE ALSO]\nThe full manual: /usr/share/doc/pickcell/README.md\n")
file(WRITE "${include_file}" "${include}")

string(REGEX REPLACE "\\.gz$" "" page "${OUT}")
execute_process(COMMAND "${HELP2MAN}" --no-info --name=${SUMMARY} --section=1
  --include=${include_file} --output=${page} "${PROGRAM}"
  RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "help2man ${NAME}: ${rc} ${err}")
endif()
# help2man knows no "Exit status:" or "Commands:" heading and makes them subsections of the one
# before; they are sections of their own in a man page.
file(READ "${page}" roff)
string(REPLACE ".SS \"Exit status:\"" ".SH \"EXIT STATUS\"" roff "${roff}")
string(REPLACE ".SS \"Commands:\"" ".SH COMMANDS" roff "${roff}")
file(WRITE "${page}" "${roff}")
# gzip -n: no name or time stamp in the file (reproducible, and what lintian asks for).
execute_process(COMMAND gzip -9nf "${page}" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "gzip ${page}: ${rc}")
endif()
