# Fails unless DOC contains EXAMPLE verbatim (the doc's example is the tested code).
file(READ ${DOC} doc)
file(READ ${EXAMPLE} example)
string(FIND "${doc}" "${example}" at)
if(at EQUAL -1)
  message(FATAL_ERROR "${DOC} does not contain ${EXAMPLE} verbatim; update the doc")
endif()
