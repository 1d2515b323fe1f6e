# The report's 3D viewer: three.js + our viewer code, bundled by esbuild into one script that
# `geosem report` copies into each report (nothing is fetched when a report is opened).
# Packages come from web/package-lock.json through `npm ci` (node_modules/ in this folder).
# Without npm the rest of geosem builds unchanged and reports fall back to tables and PNGs.

# The browser end-to-end test is registered either way, so that it reports why it is skipped.
if(GEOSEM_BUILD_TESTS)
  add_test(NAME report/browser
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test/run_e2e.sh $<TARGET_FILE:geosem>
                   ${PROJECT_BINARY_DIR}/test-artifacts/report)
  set_tests_properties(report/browser PROPERTIES TIMEOUT 300 LABELS report SKIP_RETURN_CODE 77)
endif()

find_program(GEOSEM_NPM npm)
find_program(GEOSEM_NODE node)
if(NOT GEOSEM_NPM OR NOT GEOSEM_NODE)
  message(STATUS "geosem: npm / node not found: no report viewer bundle (geosem report writes tables and PNGs)")
  return()
endif()

set(stamp ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/.package-lock.json)
add_custom_command(
  OUTPUT ${stamp}
  COMMAND ${GEOSEM_NPM} ci --no-audit --no-fund --loglevel=error
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/package.json ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
  COMMENT "npm ci in web/ (three, esbuild, playwright-core from package-lock.json)")

file(GLOB web_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.js ${CMAKE_CURRENT_SOURCE_DIR}/src/*.json)
set(bundle ${PROJECT_BINARY_DIR}/web/viewer.js)
add_custom_command(
  OUTPUT ${bundle}
  COMMAND ${GEOSEM_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/build.mjs ${bundle}
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
  DEPENDS ${web_sources} ${CMAKE_CURRENT_SOURCE_DIR}/build.mjs ${stamp}
  COMMENT "esbuild: report viewer bundle -> web/viewer.js")
add_custom_target(geosem_web ALL DEPENDS ${bundle})
set(GEOSEM_WEB_BUNDLE ${bundle} PARENT_SCOPE)
message(STATUS "geosem: report viewer bundle from web/ (npm ${GEOSEM_NPM})")
