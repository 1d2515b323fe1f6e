geosem_auto_module(report DEPS geosem::maptools geosem::eval geosem::stereo geosem::io nlohmann_json::nlohmann_json)

# The page's skeleton, its CSS and the element ids it shares with the viewer are declared once,
# in web/src/ (page.html, page.css, page_ids.json; viewer.js imports the ids too), and compiled in
# through a generated header (cmake re-runs when they change).
set(web_src ${PROJECT_SOURCE_DIR}/web/src)
file(READ ${web_src}/page.html GEOSEM_PAGE_HTML)
file(READ ${web_src}/page.css GEOSEM_PAGE_CSS)
file(READ ${web_src}/page_ids.json page_ids_json)
string(JSON page_ids_n LENGTH "${page_ids_json}")
math(EXPR page_ids_last "${page_ids_n} - 1")
set(GEOSEM_PAGE_IDS "")
foreach(i RANGE ${page_ids_last})
  string(JSON key MEMBER "${page_ids_json}" ${i})
  if(NOT key MATCHES "^_")
    string(JSON value GET "${page_ids_json}" ${key})
    string(APPEND GEOSEM_PAGE_IDS "inline constexpr const char ${key}[] = \"${value}\";\n")
  endif()
endforeach()
set(page_gen ${PROJECT_BINARY_DIR}/generated)
configure_file(page_template.h.in ${page_gen}/geosem/report/page_template.h @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${web_src}/page.html ${web_src}/page.css
             ${web_src}/page_ids.json)
target_include_directories(geosem_report PRIVATE ${page_gen})
