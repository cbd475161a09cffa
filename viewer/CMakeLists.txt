# The viewer page (viewer/src: three.js and Spark from the npm registry), bundled by Vite into
# <build>/viewer/dist, which `render --viewer` and `swap --viewer` copy next to their outputs.
# npm installs viewer/node_modules from package-lock.json once (npm ci); after that the build needs
# no network. Without Node.js >= 20.19 (Vite's floor) the page is not built: the C++ build goes on,
# `--viewer` says why it cannot work and the browser tests skip.
find_program(GH_NODE node)
find_program(GH_NPM npm)
set(GH_VIEWER_DIST ${CMAKE_CURRENT_BINARY_DIR}/dist)
set(GH_VIEWER_DIST ${GH_VIEWER_DIST} PARENT_SCOPE)
set(GH_NODE ${GH_NODE} PARENT_SCOPE)
set(GH_VIEWER_BUILT OFF)
if(GH_NODE AND GH_NPM)
  execute_process(COMMAND ${GH_NODE} --version OUTPUT_VARIABLE node_version
                  OUTPUT_STRIP_TRAILING_WHITESPACE)
  string(REGEX REPLACE "^v" "" node_version "${node_version}")
  if(node_version VERSION_GREATER_EQUAL 20.19)
    set(GH_VIEWER_BUILT ON)
  else()
    message(WARNING "Node.js ${node_version} is older than 20.19: the viewer page is not built")
  endif()
else()
  message(WARNING "node or npm not found: the viewer page is not built (scripts/install-deps.sh)")
endif()
set(GH_VIEWER_BUILT ${GH_VIEWER_BUILT} PARENT_SCOPE)
if(NOT GH_VIEWER_BUILT)
  add_custom_target(gh_viewer)
  return()
endif()

set(src ${CMAKE_CURRENT_SOURCE_DIR})
set(modules_stamp ${src}/node_modules/.package-lock.json)
add_custom_command(
  OUTPUT ${modules_stamp}
  COMMAND ${GH_NPM} ci --no-audit --no-fund --prefer-offline --loglevel=error
  # npm ci keeps the lock file's time on the stamp: touch it so the rule is not rerun every build.
  COMMAND ${CMAKE_COMMAND} -E touch ${modules_stamp}
  DEPENDS ${src}/package.json ${src}/package-lock.json
  WORKING_DIRECTORY ${src}
  COMMENT "npm ci in viewer/ (three.js, Spark, Vite, playwright-core)"
  VERBATIM)
file(GLOB page_sources CONFIGURE_DEPENDS ${src}/src/*)
add_custom_command(
  OUTPUT ${GH_VIEWER_DIST}/index.html
  COMMAND ${CMAKE_COMMAND} -E env GH_VIEWER_OUT_DIR=${GH_VIEWER_DIST}
          ${GH_NODE} ${src}/node_modules/vite/bin/vite.js build
  DEPENDS ${modules_stamp} ${page_sources} ${src}/vite.config.js
  WORKING_DIRECTORY ${src}
  COMMENT "Bundling the viewer page into ${GH_VIEWER_DIST}"
  VERBATIM)
add_custom_target(gh_viewer ALL DEPENDS ${GH_VIEWER_DIST}/index.html)
