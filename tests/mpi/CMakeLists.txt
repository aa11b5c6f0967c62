# The MPI backend under mpirun (issue 19): one state_hash across 1, 2 and 3 ranks and the serial
# run, TBB inside ranks, the input-error path. Only with the backend built (GRAINFLOW_WITH_MPI).
find_program(GRAINFLOW_MPIRUN mpirun)
if(GRAINFLOW_HAVE_MPI AND GRAINFLOW_MPIRUN)
  add_test(NAME mpi_runs
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/mpi_runs.py --grainflow $<TARGET_FILE:grainflow>
            --source ${PROJECT_SOURCE_DIR} --work ${CMAKE_CURRENT_BINARY_DIR}/work)
  # Three ranks on two cores: run alone, so that oversubscribed ranks do not starve other tests.
  set_tests_properties(mpi_runs PROPERTIES LABELS "mpi" SKIP_RETURN_CODE 77 TIMEOUT 600 RUN_SERIAL TRUE)
endif()
