# cmake -DTABLE=build/layercheck/includes.cmake -DSRC=src/flowanything -P CheckIncludes.cmake
#   [-DFILE=path -DAS=folder]: check one file as if it were in `folder`.
# Fails when a file of a module or plugin folder includes "flowanything/X/..." or opens
# namespace fa::X (X = train, nets: the modules with their own namespace) for an X that the
# folder neither is nor declares (transitively; fa_header_deps counts). Test files are skipped:
# they link what their test binary declares.
cmake_minimum_required(VERSION 3.20)
include(${TABLE})
set(namespaced train nets)

function(check_file path folder)
  set(allowed ${FA_ALLOWED_${folder}} ${folder})
  file(STRINGS ${path} includes REGEX "^[ \t]*#[ \t]*include[ \t]*[<\"]flowanything/[a-z_]+/")
  foreach(line ${includes})
    string(REGEX REPLACE "^[ \t]*#[ \t]*include[ \t]*[<\"]flowanything/([a-z_]+)/.*$" "\\1" x "${line}")
    if(NOT x IN_LIST allowed)
      message(SEND_ERROR "${path}: includes flowanything/${x}/, but ${folder} does not declare fa_${x}")
    endif()
  endforeach()
  # namespace train / fa::train / fa { namespace train, anywhere on a line.
  file(STRINGS ${path} spaces REGEX "namespace[ \t]+(fa::)?(train|nets)([ \t]|::|{|$)")
  foreach(line ${spaces})
    foreach(x ${namespaced})
      if(line MATCHES "namespace[ \t]+(fa::)?${x}([ \t]|::|{|$)" AND NOT x IN_LIST allowed)
        message(SEND_ERROR "${path}: names namespace ${x}, but ${folder} does not declare fa_${x}")
      endif()
    endforeach()
  endforeach()
endfunction()

if(FILE)
  check_file(${FILE} ${AS})
  return()
endif()
foreach(folder ${FA_FOLDERS})
  file(GLOB files ${SRC}/${folder}/*.h ${SRC}/${folder}/*.cc)
  list(FILTER files EXCLUDE REGEX "_test[.]cc$")
  foreach(f ${files})
    check_file(${f} ${folder})
  endforeach()
endforeach()
