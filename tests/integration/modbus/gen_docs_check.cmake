# Regenerates the register-map documents into a scratch directory and
# compares them byte for byte with the committed docs/.
file(REMOVE_RECURSE ${OUT})
execute_process(COMMAND ${REGS} gen-docs --map ${ROOT}/config/register_map.yaml --out ${OUT} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "tdh-regs gen-docs failed (${rc})")
endif()
foreach(f register_map.md register_tags.csv)
  execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${OUT}/${f} ${ROOT}/docs/${f} RESULT_VARIABLE diff)
  if(NOT diff EQUAL 0)
    message(FATAL_ERROR "docs/${f} is not what config/register_map.yaml generates; run: tdh-regs gen-docs --map config/register_map.yaml --out docs")
  endif()
endforeach()
message(STATUS "docs/register_map.md and docs/register_tags.csv are in sync")
