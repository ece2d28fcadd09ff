openapi: 3.1.0
info:
  title: printprep
  description: 'Mesh repair for 3D printing. Upload a mesh (STL, 3MF, OBJ); a worker closes its cracks
    and holes (Barequet & Sharir), verifies the result with manifold3d and stores the repaired mesh and
    a JSON report. Poll the job, then download the result and the report.


    Every error is `{"code": …, "message": …}` with a stable code. With API keys configured, send `Authorization:
    Bearer KEY` or `X-API-Key: KEY`; a key sees only its own jobs.'
  version: 1.0.0
paths:
  /v1/jobs:
    post:
      tags:
      - jobs
      summary: Submit a mesh for repair (or analysis)
      operationId: submit_job
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: mode
        in: query
        required: false
        schema:
          enum:
          - repair
          - analyze
          type: string
          description: 'repair, or analyze: detection only, changes nothing'
          default: repair
          title: Mode
        description: 'repair, or analyze: detection only, changes nothing'
      - name: format
        in: query
        required: false
        schema:
          anyOf:
          - type: array
            items:
              enum:
              - stl
              - 3mf
              - obj
              - ply
              type: string
          - type: 'null'
          description: Output format(s), repeatable; the first is the default download
          title: Format
        description: Output format(s), repeatable; the first is the default download
      - name: epsilon
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            exclusiveMinimum: 0
          - type: 'null'
          description: 'Voting threshold ε, mm (default: estimated)'
          examples:
          - 0.3
          title: Epsilon
        description: 'Voting threshold ε, mm (default: estimated)'
      - name: discretization
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            exclusiveMinimum: 0
          - type: 'null'
          description: Border step, mm (default 0.1)
          title: Discretization
        description: Border step, mm (default 0.1)
      - name: fill_holes
        in: query
        required: false
        schema:
          anyOf:
          - type: boolean
          - type: 'null'
          description: Triangulate remaining holes (default true)
          title: Fill Holes
        description: Triangulate remaining holes (default true)
      - name: remove_intersections
        in: query
        required: false
        schema:
          anyOf:
          - type: boolean
          - type: 'null'
          description: Cut away crossing faces and merge overlapping shells into their union (default
            true; false turns it off)
          title: Remove Intersections
        description: Cut away crossing faces and merge overlapping shells into their union (default true;
          false turns it off)
      - name: max_mismatches
        in: query
        required: false
        schema:
          anyOf:
          - type: integer
            minimum: 0
          - type: 'null'
          title: Max Mismatches
      - name: min_votes
        in: query
        required: false
        schema:
          anyOf:
          - type: integer
            minimum: 1
          - type: 'null'
          title: Min Votes
      - name: min_score
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            minimum: 0
          - type: 'null'
          title: Min Score
      - name: solidify
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - none
            - thicken
            - wrap
            type: string
          - type: 'null'
          description: 'Make an input the repair refuses (open sheet, soup) or cannot verify into a solid,
            on request: thicken (by thickness, half each side, border rounded) or wrap (the surface at
            wrap_distance around everything, cavities filled). Default none: refuse. Applied only then;
            the report''s solidify says whether and how far the surface moved'
          title: Solidify
        description: 'Make an input the repair refuses (open sheet, soup) or cannot verify into a solid,
          on request: thicken (by thickness, half each side, border rounded) or wrap (the surface at wrap_distance
          around everything, cavities filled). Default none: refuse. Applied only then; the report''s
          solidify says whether and how far the surface moved'
      - name: thickness
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            maximum: 1000.0
            exclusiveMinimum: 0
          - type: 'null'
          description: 'solidify=thicken: total thickness, mm (default 1 % of the bounding-box diagonal)'
          examples:
          - 1.0
          title: Thickness
        description: 'solidify=thicken: total thickness, mm (default 1 % of the bounding-box diagonal)'
      - name: wrap_distance
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            maximum: 1000.0
            exclusiveMinimum: 0
          - type: 'null'
          description: 'solidify=wrap: distance from the input, mm (default 0.5 % of the bounding-box
            diagonal)'
          title: Wrap Distance
        description: 'solidify=wrap: distance from the input, mm (default 0.5 % of the bounding-box diagonal)'
      - name: solidify_resolution
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            maximum: 1000.0
            exclusiveMinimum: 0
          - type: 'null'
          description: 'Level-set lattice spacing, mm (default: the offset / 2, within a budget)'
          title: Solidify Resolution
        description: 'Level-set lattice spacing, mm (default: the offset / 2, within a budget)'
      - name: filename
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 1024
          - type: 'null'
          description: 'A raw-body upload''s name (or send Content-Disposition: attachment; filename=…);
            the result''s download name follows it. Informational: it never reaches the filesystem'
          examples:
          - bracket.stl
          title: Filename
        description: 'A raw-body upload''s name (or send Content-Disposition: attachment; filename=…);
          the result''s download name follows it. Informational: it never reaches the filesystem'
      - name: callback_url
        in: query
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: POSTed the job when it finishes (see `callbacks`)
          examples:
          - https://farm.example/printprep/done
          title: Callback Url
        description: POSTed the job when it finishes (see `callbacks`)
      - name: Idempotency-Key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 255
          - type: 'null'
          description: A retry with the same key and upload returns the same job
          examples:
          - batch-7/bracket.stl
          title: Idempotency-Key
        description: A retry with the same key and upload returns the same job
      callbacks:
        job_finished:
          '{$request.query.callback_url}':
            post:
              summary: The finished job, POSTed to callback_url
              description: Sent once the job is succeeded, failed or canceled; the body is the job as
                `GET /v1/jobs/{id}` returns it. Any 2xx acknowledges it; otherwise it is retried with
                exponential backoff, and the outcome is recorded under the job's `callback`.
              operationId: job_finished
              requestBody:
                required: true
                content:
                  application/json:
                    schema:
                      $ref: '#/components/schemas/JobView'
                    examples:
                      succeeded:
                        value:
                          id: 3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                          status: succeeded
                          mode: repair
                          stage: done
                          progress: 1.0
                          formats:
                          - stl
                          - 3mf
                          options:
                            params:
                              fill_holes: true
                          upload:
                            filename: bracket.stl
                            size: 684284
                            sha256: 9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08
                            content_type: model/stl
                            format: stl
                          attempts: 1
                          cancel_requested: false
                          created_at: '2026-12-17T03:00:00Z'
                          started_at: '2026-12-17T03:00:01Z'
                          finished_at: '2026-12-17T03:00:03Z'
                          timings:
                            queue_wait: 0.8
                            run: 1.9
                            matching: 0.6
                            holes: 0.4
                          summary:
                            repair_status: repaired
                            watertight: true
                            manifold3d_ok: true
                            manifold3d_status: no_error
                            volume: 35210.5
                            borders: 4
                            matches: 2
                            matches_considered: 3
                            holes: 2
                            flips: 0
                            components_flipped: 0
                            nonmanifold_edges: 0
                          links:
                            self: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                            result: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/result
                            report: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/report
                            input: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/input
                            events: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/events
              responses:
                '204':
                  description: Successful Response
                '422':
                  description: Invalid request (code invalid_option)
                  content:
                    application/json:
                      schema:
                        $ref: '#/components/schemas/ErrorBody'
                      example:
                        code: invalid_option
                        message: 'epsilon: Input should be greater than 0'
      responses:
        '202':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
              examples:
                queued:
                  value:
                    id: 3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                    status: queued
                    mode: repair
                    progress: 0.0
                    formats:
                    - stl
                    - 3mf
                    options:
                      params:
                        fill_holes: true
                    upload:
                      filename: bracket.stl
                      size: 684284
                      content_type: model/stl
                      format: stl
                    attempts: 0
                    cancel_requested: false
                    created_at: '2026-12-17T03:00:00Z'
                    timings: {}
                    links:
                      self: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                      input: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/input
                      events: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/events
          headers:
            Location:
              schema:
                type: string
            Retry-After:
              schema:
                type: integer
        '401':
          content:
            application/json:
              example:
                code: unauthorized
                message: 'a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '409':
          content:
            application/json:
              example:
                code: result_not_ready
                message: the job is running; poll /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Conflict
        '413':
          content:
            application/json:
              example:
                code: upload_too_large
                message: the upload is larger than the limit of 536870912 bytes
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '415':
          content:
            application/json:
              example:
                code: unsupported_media_type
                message: unsupported content type 'text/html'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unsupported Media Type
        '422':
          content:
            application/json:
              example:
                code: invalid_stl
                message: 'not an STL: as binary STL it would be 84 + 50·12 = 684 bytes, it is 700 bytes'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              example:
                code: queue_full
                message: 1000 jobs are waiting (limit 1000); retry later
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
        '503':
          content:
            application/json:
              example:
                code: unavailable
                message: the queue is unreachable (ConnectionError); retry later
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Service Unavailable
        '507':
          content:
            application/json:
              example:
                code: insufficient_storage
                message: no space left for uploads; retry later
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Insufficient Storage
      requestBody:
        required: true
        description: 'The mesh: a multipart form with a `file` part (options may be form fields too),
          or the raw file as the body.'
        content:
          multipart/form-data:
            schema:
              type: object
              required:
              - file
              properties:
                file:
                  type: string
                  format: binary
              additionalProperties:
                type: string
          application/octet-stream:
            schema:
              type: string
              format: binary
          application/sla:
            schema:
              type: string
              format: binary
          application/vnd.ms-package.3dmanufacturing-3dmodel+xml:
            schema:
              type: string
              format: binary
          application/vnd.ms-pki.stl:
            schema:
              type: string
              format: binary
          application/x-off:
            schema:
              type: string
              format: binary
          application/x-ply:
            schema:
              type: string
              format: binary
          model/3mf:
            schema:
              type: string
              format: binary
          model/obj:
            schema:
              type: string
              format: binary
          model/stl:
            schema:
              type: string
              format: binary
          model/x-off:
            schema:
              type: string
              format: binary
          model/x-ply:
            schema:
              type: string
              format: binary
          model/x.stl-ascii:
            schema:
              type: string
              format: binary
          model/x.stl-binary:
            schema:
              type: string
              format: binary
    get:
      tags:
      - jobs
      summary: List jobs, newest first, with totals per status
      operationId: list_jobs
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: status
        in: query
        required: false
        schema:
          anyOf:
          - type: array
            items:
              enum:
              - queued
              - running
              - succeeded
              - failed
              - canceled
              type: string
          - type: 'null'
          description: 'Only jobs in this status (repeatable: any of them)'
          title: Status
        description: 'Only jobs in this status (repeatable: any of them)'
      - name: created_after
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          description: Only jobs created at or after this time (ISO 8601)
          title: Created After
        description: Only jobs created at or after this time (ISO 8601)
      - name: created_before
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          description: Only jobs created before this time (ISO 8601)
          title: Created Before
        description: Only jobs created before this time (ISO 8601)
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 200
          minimum: 1
          default: 50
          title: Limit
      - name: cursor
        in: query
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: next_cursor of the previous page
          title: Cursor
        description: next_cursor of the previous page
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobList'
          headers:
            ETag:
              schema:
                type: string
              description: 'Send as If-None-Match to poll: 304 while nothing changed'
        '304':
          description: 'Not modified: the ETag sent in If-None-Match is current (no body)'
        '401':
          content:
            application/json:
              example:
                code: unauthorized
                message: 'a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '422':
          content:
            application/json:
              example:
                code: invalid_stl
                message: 'not an STL: as binary STL it would be 84 + 50·12 = 684 bytes, it is 700 bytes'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
  /v1/jobs/{job_id}:
    get:
      tags:
      - jobs
      summary: A job's status, progress, summary and links
      operationId: get_job
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
              examples:
                queued:
                  value:
                    id: 3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                    status: queued
                    mode: repair
                    progress: 0.0
                    formats:
                    - stl
                    - 3mf
                    options:
                      params:
                        fill_holes: true
                    upload:
                      filename: bracket.stl
                      size: 684284
                      content_type: model/stl
                      format: stl
                    attempts: 0
                    cancel_requested: false
                    created_at: '2026-12-17T03:00:00Z'
                    timings: {}
                    links:
                      self: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                      input: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/input
                      events: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/events
                succeeded:
                  value:
                    id: 3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                    status: succeeded
                    mode: repair
                    stage: done
                    progress: 1.0
                    formats:
                    - stl
                    - 3mf
                    options:
                      params:
                        fill_holes: true
                    upload:
                      filename: bracket.stl
                      size: 684284
                      sha256: 9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08
                      content_type: model/stl
                      format: stl
                    attempts: 1
                    cancel_requested: false
                    created_at: '2026-12-17T03:00:00Z'
                    started_at: '2026-12-17T03:00:01Z'
                    finished_at: '2026-12-17T03:00:03Z'
                    timings:
                      queue_wait: 0.8
                      run: 1.9
                      matching: 0.6
                      holes: 0.4
                    summary:
                      repair_status: repaired
                      watertight: true
                      manifold3d_ok: true
                      manifold3d_status: no_error
                      volume: 35210.5
                      borders: 4
                      matches: 2
                      matches_considered: 3
                      holes: 2
                      flips: 0
                      components_flipped: 0
                      nonmanifold_edges: 0
                    links:
                      self: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                      result: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/result
                      report: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/report
                      input: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/input
                      events: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/events
                failed:
                  value:
                    id: 3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                    status: failed
                    mode: repair
                    stage: read
                    progress: 0.0
                    formats:
                    - stl
                    - 3mf
                    options:
                      params:
                        fill_holes: true
                    upload:
                      filename: bracket.stl
                      size: 684284
                      content_type: model/stl
                      format: stl
                    attempts: 1
                    cancel_requested: false
                    created_at: '2026-12-17T03:00:00Z'
                    finished_at: '2026-12-17T03:00:02Z'
                    timings: {}
                    error:
                      code: invalid_mesh
                      message: '3mf: build references object ''7'', which is not defined'
                    links:
                      self: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
                      input: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/input
                      events: /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d/events
          headers:
            Retry-After:
              schema:
                type: integer
            ETag:
              schema:
                type: string
              description: 'Send as If-None-Match to poll: 304 while nothing changed'
        '304':
          description: 'Not modified: the ETag sent in If-None-Match is current (no body)'
        '401':
          content:
            application/json:
              example:
                code: unauthorized
                message: 'a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '404':
          content:
            application/json:
              example:
                code: job_not_found
                message: no job '3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '422':
          description: Invalid request (code invalid_option)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
              example:
                code: invalid_option
                message: 'epsilon: Input should be greater than 0'
    delete:
      tags:
      - jobs
      summary: Cancel a queued or running job (202), or delete a finished one (204)
      operationId: cancel_job
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      responses:
        '202':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
        '204':
          description: Deleted with its files
        '401':
          content:
            application/json:
              example:
                code: unauthorized
                message: 'a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '404':
          content:
            application/json:
              example:
                code: job_not_found
                message: no job '3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '422':
          description: Invalid request (code invalid_option)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
              example:
                code: invalid_option
                message: 'epsilon: Input should be greater than 0'
  /v1/jobs/{job_id}/result:
    get:
      tags:
      - jobs
      summary: Download the repaired mesh
      operationId: get_result
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: format
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - stl
            - 3mf
            - obj
            - ply
            type: string
          - type: 'null'
          description: 'One of the job''s formats (default: its first)'
          title: Format
        description: 'One of the job''s formats (default: its first)'
      - name: op
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - union
            - intersection
            - difference
            type: string
          - type: 'null'
          description: 'A CSG job''s operation (required after op=all; default: the one it computed)'
          title: Op
        description: 'A CSG job''s operation (required after op=all; default: the one it computed)'
      responses:
        '200':
          description: The repaired mesh, as an attachment
          content:
            model/stl:
              schema:
                type: string
                format: binary
            model/3mf:
              schema:
                type: string
                format: binary
            model/obj:
              schema:
                type: string
                format: binary
            application/x-ply:
              schema:
                type: string
                format: binary
        '401':
          content:
            application/json:
              example:
                code: unauthorized
                message: 'a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '404':
          content:
            application/json:
              example:
                code: job_not_found
                message: no job '3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '409':
          content:
            application/json:
              example:
                code: result_not_ready
                message: the job is running; poll /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Conflict
        '422':
          description: Invalid request (code invalid_option)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
              example:
                code: invalid_option
                message: 'epsilon: Input should be greater than 0'
  /v1/jobs/{job_id}/report:
    get:
      tags:
      - jobs
      summary: The pipeline's JSON report (matches, holes, flips, verification)
      description: 'A repair or analyze job''s `RepairReport`; a CSG job''s `CsgReport` (`kind: csg`).'
      operationId: get_report
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                anyOf:
                - $ref: '#/components/schemas/RepairReport'
                - $ref: '#/components/schemas/CsgReport'
                title: Response 200 Get Report
        '401':
          content:
            application/json:
              example:
                code: unauthorized
                message: 'a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '404':
          content:
            application/json:
              example:
                code: job_not_found
                message: no job '3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '409':
          content:
            application/json:
              example:
                code: result_not_ready
                message: the job is running; poll /v1/jobs/3f2b8c1e-5d4a-4e7b-9c3d-2a1f0e9b8c7d
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Conflict
        '422':
          description: Invalid request (code invalid_option)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
              example:
                code: invalid_option
                message: 'epsilon: Input should be greater than 0'
  /v1/csg:
    post:
      tags:
      - csg
      summary: Submit two or more solids for a boolean (union, intersection, difference, or all three)
      description: The job is then polled, downloaded (`/result?op=`), reported (a `CsgReport`) and deleted
        under `/v1/jobs/{id}`; `callback_url` is POSTed the finished job as for a repair (see `submit_job`'s
        callbacks).
      operationId: submit_csg
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: op
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - union
            - intersection
            - difference
            - all
            type: string
          - type: 'null'
          description: union, intersection, difference (the first minus the rest, in part order), or all
            (the three from one pass; download each with /result?op=). Default union
          title: Op
        description: union, intersection, difference (the first minus the rest, in part order), or all
          (the three from one pass; download each with /result?op=). Default union
      - name: format
        in: query
        required: false
        schema:
          anyOf:
          - type: array
            items:
              enum:
              - stl
              - 3mf
              - obj
              - ply
              type: string
          - type: 'null'
          description: Output format(s) of every result, repeatable; the first is the default download
          title: Format
        description: Output format(s) of every result, repeatable; the first is the default download
      - name: callback_url
        in: query
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: POSTed the job when it finishes (see `callbacks`)
          title: Callback Url
        description: POSTed the job when it finishes (see `callbacks`)
      responses:
        '202':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobView'
              examples:
                queued_csg:
                  value:
                    id: 7c1d9e2a-4b3f-4a8e-9d6c-5e0f1a2b3c4d
                    status: queued
                    mode: csg
                    progress: 0.0
                    formats:
                    - stl
                    options:
                      operation: all
                      params:
                        fill_holes: true
                    upload:
                      filename: housing.stl
                      size: 1368568
                      sha256: 2c26b46b68ffc68ff99b453c1d30413413422d706483bfa0f98a5e886266e7ae
                      content_type: model/stl
                      format: stl
                    attempts: 0
                    cancel_requested: false
                    created_at: '2026-12-17T03:00:00Z'
                    timings: {}
                    links:
                      self: /v1/jobs/7c1d9e2a-4b3f-4a8e-9d6c-5e0f1a2b3c4d
                      input: /v1/jobs/7c1d9e2a-4b3f-4a8e-9d6c-5e0f1a2b3c4d/input
                      events: /v1/jobs/7c1d9e2a-4b3f-4a8e-9d6c-5e0f1a2b3c4d/events
                    inputs:
                    - filename: housing.stl
                      size: 684284
                      sha256: 9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08
                      content_type: model/stl
                      format: stl
                    - filename: bore.stl
                      size: 684284
                      sha256: fcde2b2edba56bf408601fb721fe9b5c338d10ee429ea04fae5511b68fbf8fb9
                      content_type: model/stl
                      format: stl
          headers:
            Location:
              schema:
                type: string
            Retry-After:
              schema:
                type: integer
        '401':
          content:
            application/json:
              example:
                code: unauthorized
                message: 'a valid API key is required (Authorization: Bearer KEY or X-API-Key: KEY)'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '413':
          content:
            application/json:
              example:
                code: upload_too_large
                message: the upload is larger than the limit of 536870912 bytes
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '415':
          content:
            application/json:
              example:
                code: unsupported_media_type
                message: unsupported content type 'text/html'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unsupported Media Type
        '422':
          content:
            application/json:
              example:
                code: invalid_stl
                message: 'not an STL: as binary STL it would be 84 + 50·12 = 684 bytes, it is 700 bytes'
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              example:
                code: queue_full
                message: 1000 jobs are waiting (limit 1000); retry later
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
        '503':
          content:
            application/json:
              example:
                code: unavailable
                message: the queue is unreachable (ConnectionError); retry later
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Service Unavailable
        '507':
          content:
            application/json:
              example:
                code: insufficient_storage
                message: no space left for uploads; retry later
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Insufficient Storage
      requestBody:
        required: true
        description: 'Two or more solids as file parts named `file` (repeated) or `files`, in operand
          order (difference: the first minus the rest); options may be form fields too.'
        content:
          multipart/form-data:
            schema:
              type: object
              required:
              - file
              properties:
                file:
                  type: array
                  items:
                    type: string
                    format: binary
                  minItems: 2
                files:
                  type: array
                  items:
                    type: string
                    format: binary
                op:
                  type: string
                  enum:
                  - union
                  - intersection
                  - difference
                  - all
                format:
                  type: array
                  items:
                    type: string
                    enum:
                    - stl
                    - 3mf
                    - obj
                    - ply
                callback_url:
                  type: string
                  format: uri
  /v1/jobs/{job_id}/events:
    get:
      tags:
      - jobs
      summary: 'Follow a job: status, stage and progress as server-sent events'
      description: '`text/event-stream`, one event per change, each with an `id:`:


        - `status` `{"status", "attempts"}`: queued, running, then succeeded / failed / canceled

        - `stage` `{"stage", "index"}`: every pipeline stage of the run, in order, once each

        - `progress` `{"stage", "progress"}`: the fraction done (the latest; intermediate values may be
        skipped)

        - `job`: the finished job, as `GET /v1/jobs/{id}` returns it; then the stream closes


        Reconnecting with `Last-Event-ID` (an EventSource does it by itself) sends every status and

        stage after that event, and the current progress: nothing is missed.'
      operationId: job_events
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: Last-Event-ID
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: The id of the last event received
          title: Last-Event-Id
        description: The id of the last event received
      responses:
        '200':
          description: The event stream
          content:
            text/event-stream:
              schema:
                type: string
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '422':
          description: Invalid request (code invalid_option)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
              example:
                code: invalid_option
                message: 'epsilon: Input should be greater than 0'
  /v1/jobs/{job_id}/preview:
    get:
      tags:
      - jobs
      summary: 'The preview PNG: input (left) and result (right), additions coloured by kind'
      operationId: get_preview
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      responses:
        '200':
          description: PNG, 2:1, transparent background; stitches magenta, hole fills orange, flipped
            faces blue, intersection cuts green on grey
          content:
            image/png:
              schema:
                type: string
                format: binary
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '409':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Conflict
        '422':
          description: Invalid request (code invalid_option)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
              example:
                code: invalid_option
                message: 'epsilon: Input should be greater than 0'
  /v1/jobs/{job_id}/overlay:
    get:
      tags:
      - jobs
      summary: The result as GLB, one primitive per face kind (the overlay)
      operationId: get_overlay
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      responses:
        '200':
          description: 'glTF 2.0 binary: nodes and materials named original, stitch, hole, flipped, intersection
            (those present), sharing one vertex buffer'
          content:
            model/gltf-binary:
              schema:
                type: string
                format: binary
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '409':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Conflict
        '422':
          description: Invalid request (code invalid_option)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
              example:
                code: invalid_option
                message: 'epsilon: Input should be greater than 0'
  /v1/jobs/{job_id}/input:
    get:
      tags:
      - jobs
      summary: The upload, as it was received
      operationId: get_input
      security:
      - BearerKey: []
      - ApiKeyHeader: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      responses:
        '200':
          description: The uploaded mesh, with the media type it was sent as
          content:
            application/octet-stream:
              schema:
                type: string
                format: binary
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '422':
          description: Invalid request (code invalid_option)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
              example:
                code: invalid_option
                message: 'epsilon: Input should be greater than 0'
  /healthz:
    get:
      tags:
      - system
      summary: The process answers
      operationId: healthz
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
  /readyz:
    get:
      tags:
      - system
      summary: Database, queue and storage are reachable, and a worker was seen within the lease
      operationId: readyz
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
        '503':
          description: Service Unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
  /metrics:
    get:
      tags:
      - system
      summary: Prometheus metrics
      operationId: prometheus_metrics
      responses:
        '200':
          description: Successful Response
          content:
            text/plain:
              schema:
                type: string
components:
  schemas:
    CallbackView:
      properties:
        url:
          type: string
          title: Url
        status:
          type: string
          enum:
          - pending
          - delivered
          - failed
          title: Status
        attempts:
          type: integer
          title: Attempts
        next_attempt_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Next Attempt At
          description: When the next delivery attempt is due (pending).
        error:
          anyOf:
          - type: string
          - type: 'null'
          title: Error
          description: 'The last attempt''s failure, without network detail: refused by address policy,
            connection failed, timed out, HTTP <status>.'
      type: object
      required:
      - url
      - status
      - attempts
      title: CallbackView
    CleanupReport:
      properties:
        vertices_in:
          type: integer
          title: Vertices In
          default: 0
        vertices_welded:
          type: integer
          title: Vertices Welded
          description: Vertices merged into a bit-identical twin.
          default: 0
        unreferenced_vertices:
          type: integer
          title: Unreferenced Vertices
          default: 0
        degenerate_repeated_index:
          type: integer
          title: Degenerate Repeated Index
          description: 'Faces dropped: a vertex repeated.'
          default: 0
        degenerate_zero_area:
          type: integer
          title: Degenerate Zero Area
          description: 'Faces dropped: zero area, non-repeated vertices.'
          default: 0
        duplicate_faces:
          type: integer
          title: Duplicate Faces
          description: 'Faces dropped: same vertex set as an earlier face.'
          default: 0
        faces_out:
          type: integer
          title: Faces Out
          default: 0
        vertices_out:
          type: integer
          title: Vertices Out
          default: 0
      type: object
      title: CleanupReport
    CsgInputReport:
      properties:
        name:
          type: string
          title: Name
        triangles:
          type: integer
          title: Triangles
          default: 0
        repaired_first:
          type: boolean
          title: Repaired First
          description: 'Not a closed solid as given: the repair pipeline ran first.'
          default: false
        repair_status:
          anyOf:
          - type: string
            enum:
            - repaired
            - already_solid
            - refused
            - unverified
            - analyzed
          - type: 'null'
          title: Repair Status
          description: The pipeline's status when it ran first.
        self_intersections_resolved:
          type: boolean
          title: Self Intersections Resolved
          description: Its own crossing faces were resolved first.
          default: false
        verification:
          $ref: '#/components/schemas/VerifyReport'
          description: The operand as given.
      type: object
      required:
      - name
      title: CsgInputReport
      description: One operand of a CSG job, as read and as it entered the boolean.
    CsgReport:
      properties:
        version:
          type: integer
          title: Version
          default: 1
        kind:
          type: string
          const: csg
          title: Kind
          default: csg
        status:
          type: string
          enum:
          - done
          - unverified
          title: Status
          description: 'done: every result verified (or empty); unverified: a result failed verification
            (see it).'
        operation:
          type: string
          enum:
          - union
          - intersection
          - difference
          - all
          title: Operation
        inputs:
          items:
            $ref: '#/components/schemas/CsgInputReport'
          type: array
          title: Inputs
        results:
          additionalProperties:
            $ref: '#/components/schemas/CsgResultReport'
          type: object
          title: Results
          description: Per operation.
        timings:
          additionalProperties:
            type: number
          type: object
          title: Timings
          description: Seconds per stage.
        warnings:
          items:
            type: string
          type: array
          title: Warnings
      type: object
      required:
      - status
      - operation
      title: CsgReport
      description: The report of ``printprep csg`` and of a CSG job (Segal & Sequin booleans of two or
        more solids).
    CsgResultReport:
      properties:
        operation:
          type: string
          enum:
          - union
          - intersection
          - difference
          title: Operation
        empty:
          type: boolean
          title: Empty
          description: The result has no volume (an intersection of disjoint solids).
          default: false
        intersections:
          $ref: '#/components/schemas/IntersectionReport'
        verification:
          $ref: '#/components/schemas/VerifyReport'
      type: object
      required:
      - operation
      title: CsgResultReport
      description: 'One result of a CSG job: the engine''s figures and the verification of what was written.'
    EpsilonEstimate:
      properties:
        value:
          type: number
          title: Value
        method:
          type: string
          title: Method
        samples:
          type: integer
          title: Samples
          default: 0
        detail:
          additionalProperties:
            type: number
          type: object
          title: Detail
      type: object
      required:
      - value
      - method
      title: EpsilonEstimate
    ErrorBody:
      properties:
        code:
          type: string
          enum:
          - internal_error
          - unauthorized
          - not_found
          - job_not_found
          - method_not_allowed
          - conflict
          - result_not_ready
          - job_failed
          - job_canceled
          - analyze_has_no_result
          - format_not_requested
          - report_unavailable
          - preview_unavailable
          - idempotency_key_reused
          - body_timeout
          - upload_too_large
          - unsupported_media_type
          - invalid_request
          - invalid_option
          - missing_file
          - empty_upload
          - not_a_mesh
          - invalid_stl
          - invalid_3mf
          - invalid_obj
          - invalid_ply
          - invalid_off
          - empty_mesh
          - queue_full
          - quota_exceeded
          - unavailable
          - too_many_uploads
          - insufficient_storage
          title: Code
          description: Stable, machine-readable error code (one of the enum; see the API section of the
            README for which status answers which).
          examples:
          - job_not_found
        message:
          type: string
          title: Message
          description: What is wrong, for a human.
          examples:
          - no job '0b9e…'
      type: object
      required:
      - code
      - message
      title: ErrorBody
    Flag:
      properties:
        kind:
          type: string
          title: Kind
          description: ambiguous_vertex_plane, grazing_edge, merge_chain, cut_failed, coplanar_fold, not_closed,
            winding_ambiguous, ...
        faces:
          items:
            type: integer
          type: array
          title: Faces
          description: Input face indices involved (into the concatenated inputs).
        point:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Point
          description: Where it happened.
          default:
          - 0.0
          - 0.0
          - 0.0
        note:
          type: string
          title: Note
          default: ''
      type: object
      required:
      - kind
      title: Flag
      description: A place where a tolerance decided topology (the paper's tolerance errors, section "Numerical
        accuracy").
    FlippedComponent:
      properties:
        component:
          type: integer
          title: Component
        faces:
          type: integer
          title: Faces
        centroid:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Centroid
          description: The mean corner of its faces.
        bbox_min:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Bbox Min
        bbox_max:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Bbox Max
      type: object
      required:
      - component
      - faces
      - centroid
      - bbox_min
      - bbox_max
      title: FlippedComponent
      description: A component turned over by match selection, and where it is (model coordinates).
    Health:
      properties:
        status:
          type: string
          enum:
          - ok
          - unavailable
          title: Status
        checks:
          additionalProperties:
            type: string
          type: object
          title: Checks
      type: object
      required:
      - status
      title: Health
    HoleReport:
      properties:
        id:
          type: integer
          title: Id
        vertices:
          type: integer
          title: Vertices
        perimeter:
          type: number
          title: Perimeter
        fill_area:
          type: number
          title: Fill Area
        triangles_added:
          type: integer
          title: Triangles Added
        vertices_added:
          type: integer
          title: Vertices Added
          default: 0
        method:
          type: string
          enum:
          - dp
          - dp_split
          - dp_plane
          - dp_refined_faired
          - dp_refined_plane
          - dp_refined_sphere
          - dp_refined_cylinder
          - dp_refined_cone
          - dp_refined_faces
          - centre_fan
          - degenerate
          title: Method
          default: dp
        centroid:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Centroid
        bbox_min:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Bbox Min
        bbox_max:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Bbox Max
        note:
          anyOf:
          - type: string
          - type: 'null'
          title: Note
      type: object
      required:
      - id
      - vertices
      - perimeter
      - fill_area
      - triangles_added
      - centroid
      - bbox_min
      - bbox_max
      title: HoleReport
    InputReport:
      properties:
        format:
          type: string
          title: Format
          description: stl-binary, stl-ascii, obj, ply, off, 3mf
        bytes:
          type: integer
          title: Bytes
          default: 0
        triangles_declared:
          anyOf:
          - type: integer
          - type: 'null'
          title: Triangles Declared
          description: Binary STL header count, when there is one.
        triangles_read:
          type: integer
          title: Triangles Read
          default: 0
        vertices_read:
          type: integer
          title: Vertices Read
          default: 0
        bbox_min:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Bbox Min
          default:
          - 0.0
          - 0.0
          - 0.0
        bbox_max:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Bbox Max
          default:
          - 0.0
          - 0.0
          - 0.0
        bbox_diagonal:
          type: number
          title: Bbox Diagonal
          default: 0.0
        units_assumed:
          type: string
          title: Units Assumed
          default: mm
        unit:
          anyOf:
          - type: string
          - type: 'null'
          title: Unit
          description: 'The unit the file declares (3MF: micron, millimeter, centimeter, inch, foot, meter);
            coordinates here and in the result are converted to mm.'
        scale_to_mm:
          type: number
          title: Scale To Mm
          description: Millimetres per unit of the file.
          default: 1.0
        objects:
          type: integer
          title: Objects
          description: Objects in the file (3MF build items, OBJ o/g groups), repaired one by one.
          default: 1
        metadata:
          additionalProperties:
            type: string
          type: object
          title: Metadata
          description: The file's model metadata (3MF).
        warnings:
          items:
            type: string
          type: array
          title: Warnings
      type: object
      required:
      - format
      title: InputReport
    IntersectionReport:
      properties:
        status:
          type: string
          enum:
          - not_run
          - done
          - flagged
          title: Status
          description: 'done: result produced with no tolerance decision; flagged: produced near an ambiguity
            (see flags) or not closed.'
          default: not_run
        note:
          anyOf:
          - type: string
          - type: 'null'
          title: Note
          description: Free text, e.g. why the stage was skipped.
        operation:
          anyOf:
          - type: string
          - type: 'null'
          title: Operation
          description: resolve, union, intersection, difference.
        tolerance:
          type: number
          title: Tolerance
          description: Length tolerance used (vertex tolerance region radius).
          default: 0.0
        tolerance_derived:
          type: boolean
          title: Tolerance Derived
          description: True when derived from the bounding-box diagonal.
          default: true
        pairs_considered:
          type: integer
          title: Pairs Considered
          description: Face pairs the broad phase had to decide (paper's 'pairs considered').
          default: 0
        pairs_rejected_by_boxes:
          type: integer
          title: Pairs Rejected By Boxes
          description: Of those, rejected because their bounding boxes do not overlap.
          default: 0
        pairs_tested:
          type: integer
          title: Pairs Tested
          description: Face pairs passed to the narrow phase.
          default: 0
        pairs_adjacent:
          type: integer
          title: Pairs Adjacent
          description: Tested pairs sharing an edge in one shell (only a coplanar fold can intersect).
          default: 0
        pairs_coplanar:
          type: integer
          title: Pairs Coplanar
          description: Tested pairs found coplanar within tolerance.
          default: 0
        pairs_intersecting:
          type: integer
          title: Pairs Intersecting
          description: Pairs whose intersection is a segment of positive length.
          default: 0
        cuts:
          type: integer
          title: Cuts
          description: Intersection segments inserted (after splitting at crossings).
          default: 0
        new_vertices:
          type: integer
          title: New Vertices
          description: Vertices created on intersection lines.
          default: 0
        faces_cut:
          type: integer
          title: Faces Cut
          description: Input faces re-triangulated because a segment or a split edge touched them.
          default: 0
        faces_removed_interior:
          type: integer
          title: Faces Removed Interior
          description: Output faces of the arrangement dropped as not on the result's boundary.
          default: 0
        area_removed_interior:
          type: number
          title: Area Removed Interior
          description: Their total area.
          default: 0.0
        shells_in:
          type: integer
          title: Shells In
          description: Connected shells in the input(s).
          default: 0
        shells_out:
          type: integer
          title: Shells Out
          description: Connected shells in the result.
          default: 0
        shells_merged:
          type: integer
          title: Shells Merged
          description: Input shells that touch or overlap another and were joined with it.
          default: 0
        vertices_merged_within_tolerance:
          type: integer
          title: Vertices Merged Within Tolerance
          description: Points merged into another within the tolerance.
          default: 0
        patches:
          type: integer
          title: Patches
          description: Patches (regions bounded by intersection edges) classified.
          default: 0
        coplanar_patches_dropped:
          type: integer
          title: Coplanar Patches Dropped
          description: Coincident patches dropped by the paper's Table 1.
          default: 0
        float32_faces_checked:
          type: integer
          title: Float32 Faces Checked
          description: Faces with a corner that rounding to float32 (as STL stores it) moved, checked
            for crossings against the faces their boxes reach.
          default: 0
        float32_crossings_fixed:
          type: integer
          title: Float32 Crossings Fixed
          description: Face pairs that crossed once rounded to float32 but not before (thin cut pieces
            folding), undone.
          default: 0
        float32_edges_collapsed:
          type: integer
          title: Float32 Edges Collapsed
          description: Edges a few float32 steps long collapsed to undo them.
          default: 0
        float32_corners_rerounded:
          type: integer
          title: Float32 Corners Rerounded
          description: Corners rounded to another float32 point around them (at most one step away) to
            undo them.
          default: 0
        float32_crossings_left:
          type: integer
          title: Float32 Crossings Left
          description: 'Face pairs that rounding made cross and no fix undid (past the fix budget, a lower
            bound: the search stops there and none is mended).'
          default: 0
        push_crossings_left:
          type: integer
          title: Push Crossings Left
          description: Face pairs that pushing the copies of split vertices apart (so that touching solids
            stay distinct in float32) made cross, and that no shorter or inward push cleared; counted
            where the union is closed.
          default: 0
        closed:
          type: boolean
          title: Closed
          description: Every edge of the result has exactly two faces, oppositely wound.
          default: true
        flags:
          items:
            $ref: '#/components/schemas/Flag'
          type: array
          title: Flags
          description: Tolerance errors and ambiguities.
        flags_total:
          type: integer
          title: Flags Total
          description: Number of flags before the list was capped.
          default: 0
        timings:
          additionalProperties:
            type: number
          type: object
          title: Timings
          description: 'Seconds per phase: broad, narrow, cut, classify, output.'
      type: object
      title: IntersectionReport
      description: 'Intersection removal and CSG (Segal & Sequin): the paper''s figures, what was cut
        and dropped, flags.'
    JobError:
      properties:
        code:
          type: string
          title: Code
          description: timeout, memory_limit, worker_crash, worker_lost, invalid_mesh (and its refinements
            empty_mesh, truncated_mesh, non_finite, unsupported_format), refused, unverified, canceled,
            internal_error
        message:
          type: string
          title: Message
      type: object
      required:
      - code
      - message
      title: JobError
    JobLinks:
      properties:
        self:
          type: string
          title: Self
        result:
          anyOf:
          - type: string
          - type: 'null'
          title: Result
          description: 'Present once the job succeeded (repair and CSG jobs: a CSG job''s first operation).'
        results:
          anyOf:
          - additionalProperties:
              type: string
            type: object
          - type: 'null'
          title: Results
          description: 'A succeeded CSG job''s result per operation (union, intersection, difference:
            the ones it computed).'
        report:
          anyOf:
          - type: string
          - type: 'null'
          title: Report
          description: Present once a report exists.
        preview:
          anyOf:
          - type: string
          - type: 'null'
          title: Preview
          description: PNG, input (left) and result (right), the faces the repair added coloured by kind;
            present once a repair job succeeded.
        overlay:
          anyOf:
          - type: string
          - type: 'null'
          title: Overlay
          description: GLB (glTF 2.0) of the result, one primitive per face kind (original, stitch, hole,
            flipped, intersection); present once a repair job succeeded.
        input:
          type: string
          title: Input
          description: The upload, as it was received.
        events:
          type: string
          title: Events
          description: 'Server-sent events: status, stage and progress as they change, then the finished
            job.'
      type: object
      required:
      - self
      - input
      - events
      title: JobLinks
    JobList:
      properties:
        items:
          items:
            $ref: '#/components/schemas/JobView'
          type: array
          title: Items
        next_cursor:
          anyOf:
          - type: string
          - type: 'null'
          title: Next Cursor
          description: Pass as ?cursor= for the next (older) page; null at the end.
        totals:
          additionalProperties:
            type: integer
          propertyNames:
            enum:
            - queued
            - running
            - succeeded
            - failed
            - canceled
          type: object
          title: Totals
          description: 'The caller''s jobs per status (every status), within the time filter but whatever
            the status filter: a dashboard''s header.'
      type: object
      required:
      - items
      - next_cursor
      - totals
      title: JobList
    JobSummary:
      properties:
        repair_status:
          type: string
          enum:
          - repaired
          - already_solid
          - refused
          - unverified
          - analyzed
          title: Repair Status
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
        watertight:
          type: boolean
          title: Watertight
        manifold3d_ok:
          type: boolean
          title: Manifold3D Ok
        manifold3d_status:
          type: string
          enum:
          - not_run
          - no_error
          - non_finite_vertex
          - not_manifold
          - vertex_out_of_bounds
          - properties_wrong_length
          - missing_position_properties
          - merge_vectors_different_lengths
          - merge_index_out_of_bounds
          - transform_wrong_length
          - run_index_wrong_length
          - face_id_wrong_length
          - invalid_construction
          - result_too_large
          - invalid_tangents
          - cancelled
          - exception
          title: Manifold3D Status
        volume:
          type: number
          title: Volume
        borders:
          type: integer
          title: Borders
        matches:
          type: integer
          title: Matches
          description: 'Accepted matches (analyze: candidate matches found).'
        matches_considered:
          type: integer
          title: Matches Considered
          description: Candidate matches scored.
        holes:
          type: integer
          title: Holes
        flips:
          type: integer
          title: Flips
          description: Faces flipped (for consistency and by match selection).
        components_flipped:
          type: integer
          title: Components Flipped
        nonmanifold_edges:
          type: integer
          title: Nonmanifold Edges
      type: object
      required:
      - repair_status
      - watertight
      - manifold3d_ok
      - manifold3d_status
      - volume
      - borders
      - matches
      - matches_considered
      - holes
      - flips
      - components_flipped
      - nonmanifold_edges
      title: JobSummary
      description: The headline of the report (for repair jobs, of the result; for analyze jobs, of the
        input).
    JobView:
      properties:
        id:
          type: string
          title: Id
        status:
          type: string
          enum:
          - queued
          - running
          - succeeded
          - failed
          - canceled
          title: Status
        mode:
          type: string
          enum:
          - repair
          - analyze
          - csg
          title: Mode
        stage:
          anyOf:
          - type: string
          - type: 'null'
          title: Stage
          description: Pipeline stage being run (running jobs) or the last one.
        progress:
          type: number
          maximum: 1.0
          minimum: 0.0
          title: Progress
        formats:
          items:
            type: string
            enum:
            - stl
            - 3mf
            - obj
            - ply
          type: array
          title: Formats
        options:
          additionalProperties: true
          type: object
          title: Options
          description: The effective options, server defaults filled in.
        upload:
          $ref: '#/components/schemas/UploadView'
          description: 'The upload (a CSG job: its first operand, size and sha256 of all of them; see
            inputs).'
        inputs:
          anyOf:
          - items:
              $ref: '#/components/schemas/UploadView'
            type: array
          - type: 'null'
          title: Inputs
          description: A CSG job's operands, in part order.
        attempts:
          type: integer
          title: Attempts
          description: Runs started (a job whose worker died is run again).
        cancel_requested:
          type: boolean
          title: Cancel Requested
        created_at:
          type: string
          format: date-time
          title: Created At
        started_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Started At
        finished_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Finished At
        expires_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Expires At
          description: When the finished job and its files are deleted (PRINTPREP_RETENTION_S after it
            finished).
        timings:
          additionalProperties:
            type: number
          type: object
          title: Timings
          description: queue_wait, run, and seconds per pipeline stage.
        summary:
          anyOf:
          - $ref: '#/components/schemas/JobSummary'
          - type: 'null'
        error:
          anyOf:
          - $ref: '#/components/schemas/JobError'
          - type: 'null'
        callback:
          anyOf:
          - $ref: '#/components/schemas/CallbackView'
          - type: 'null'
        links:
          $ref: '#/components/schemas/JobLinks'
      type: object
      required:
      - id
      - status
      - mode
      - stage
      - progress
      - formats
      - options
      - upload
      - attempts
      - cancel_requested
      - created_at
      - started_at
      - finished_at
      - timings
      - summary
      - error
      - callback
      - links
      title: JobView
    MatchReport:
      properties:
        id:
          type: integer
          title: Id
        border_a:
          type: integer
          title: Border A
        border_b:
          type: integer
          title: Border B
        component_a:
          type: integer
          title: Component A
        component_b:
          type: integer
          title: Component B
        kind:
          type: string
          enum:
          - direct
          - inverted
          - artificial
          title: Kind
        points:
          type: integer
          title: Points
          description: Discretized point pairs (votes) along the match.
        length:
          type: number
          title: Length
          description: Arc length of the match, mm.
        mean_gap:
          type: number
          title: Mean Gap
        max_gap:
          type: number
          title: Max Gap
        score:
          type: number
          title: Score
        accepted:
          type: boolean
          title: Accepted
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
          description: Why it was rejected, when it was.
        vertices_a:
          type: integer
          title: Vertices A
          description: Original border vertices covered on border a.
          default: 0
        vertices_b:
          type: integer
          title: Vertices B
          description: Original border vertices covered on border b.
          default: 0
        triangles_added:
          type: integer
          title: Triangles Added
          default: 0
        zipped:
          type: boolean
          title: Zipped
          description: Closed by moving its vertices onto the other side's (within the gap) and splitting
            the faces along it, instead of by a strip of new triangles.
          default: false
        centroid:
          anyOf:
          - prefixItems:
            - type: number
            - type: number
            - type: number
            type: array
            maxItems: 3
            minItems: 3
          - type: 'null'
          title: Centroid
          description: 'Where it was stitched: the mean corner of its triangles, or of the pieces of the
            faces its zip split, model coordinates (null when neither).'
        bbox_min:
          anyOf:
          - prefixItems:
            - type: number
            - type: number
            - type: number
            type: array
            maxItems: 3
            minItems: 3
          - type: 'null'
          title: Bbox Min
          description: Bounding box of those triangles (null when none).
        bbox_max:
          anyOf:
          - prefixItems:
            - type: number
            - type: number
            - type: number
            type: array
            maxItems: 3
            minItems: 3
          - type: 'null'
          title: Bbox Max
      type: object
      required:
      - id
      - border_a
      - border_b
      - component_a
      - component_b
      - kind
      - points
      - length
      - mean_gap
      - max_gap
      - score
      - accepted
      title: MatchReport
    ObjectReport:
      properties:
        index:
          type: integer
          title: Index
        name:
          type: string
          title: Name
        status:
          anyOf:
          - type: string
            enum:
            - repaired
            - already_solid
            - refused
            - unverified
            - analyzed
          - type: string
            const: failed
          title: Status
          description: 'The object''s repair status; failed: it could not be read or repaired (error says
            why).'
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
        error:
          anyOf:
          - type: string
          - type: 'null'
          title: Error
          description: 'code: message, when status is failed.'
        in_output:
          type: boolean
          title: In Output
          description: Whether the object is in the result (failed and refused ones are not).
        triangles_read:
          type: integer
          title: Triangles Read
          default: 0
        vertices_read:
          type: integer
          title: Vertices Read
          default: 0
        bbox_min:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Bbox Min
          default:
          - 0.0
          - 0.0
          - 0.0
        bbox_max:
          prefixItems:
          - type: number
          - type: number
          - type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Bbox Max
          default:
          - 0.0
          - 0.0
          - 0.0
        transform:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Transform
          description: Build transform, 4x4 row-major (mm), when the file places the object with one.
        matches:
          type: integer
          title: Matches
          description: Accepted matches.
          default: 0
        matches_considered:
          type: integer
          title: Matches Considered
          default: 0
        holes:
          type: integer
          title: Holes
          default: 0
        faces_flipped:
          type: integer
          title: Faces Flipped
          default: 0
        verification:
          anyOf:
          - $ref: '#/components/schemas/VerifyReport'
          - type: 'null'
      type: object
      required:
      - index
      - name
      - status
      - in_output
      title: ObjectReport
      description: One object of a multi-object file (a 3MF build item, an OBJ group), repaired on its
        own.
    ParameterValue:
      properties:
        value:
          anyOf:
          - type: number
          - type: integer
          - type: boolean
          - type: string
          - items:
              type: number
            type: array
          - type: 'null'
          title: Value
        source:
          type: string
          enum:
          - default
          - user
          - estimated
          - scaled
          title: Source
        note:
          anyOf:
          - type: string
          - type: 'null'
          title: Note
      type: object
      required:
      - value
      - source
      title: ParameterValue
    RemovedItem:
      properties:
        kind:
          type: string
          title: Kind
          description: 'What was removed: degenerate_faces, duplicate_faces, sliver, component, ...'
        count:
          type: integer
          title: Count
        reason:
          type: string
          title: Reason
      type: object
      required:
      - kind
      - count
      - reason
      title: RemovedItem
    RepairReport:
      properties:
        version:
          type: integer
          title: Version
          default: 1
        status:
          type: string
          enum:
          - repaired
          - already_solid
          - refused
          - unverified
          - analyzed
          title: Status
          description: 'repaired / already_solid: output verified; refused: input bounds no volume; unverified:
            output written but verification failed; analyzed: detection only.'
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
          description: Why, when the status is refused or unverified.
        input:
          $ref: '#/components/schemas/InputReport'
        cleanup:
          $ref: '#/components/schemas/CleanupReport'
        topology:
          $ref: '#/components/schemas/TopologyReport'
        parameters:
          additionalProperties:
            $ref: '#/components/schemas/ParameterValue'
          type: object
          title: Parameters
        epsilon:
          anyOf:
          - $ref: '#/components/schemas/EpsilonEstimate'
          - type: 'null'
        matches:
          items:
            $ref: '#/components/schemas/MatchReport'
          type: array
          title: Matches
        selection:
          $ref: '#/components/schemas/SelectionReport'
        holes:
          items:
            $ref: '#/components/schemas/HoleReport'
          type: array
          title: Holes
        removed:
          items:
            $ref: '#/components/schemas/RemovedItem'
          type: array
          title: Removed
        intersections:
          $ref: '#/components/schemas/IntersectionReport'
        solidify:
          $ref: '#/components/schemas/SolidifyReport'
          description: 'solidify=thicken|wrap: whether the result is a level set around the input, and
            how far it lies.'
        input_verification:
          anyOf:
          - $ref: '#/components/schemas/VerifyReport'
          - type: 'null'
          description: manifold3d status of the input.
        verification:
          $ref: '#/components/schemas/VerifyReport'
        table1:
          $ref: '#/components/schemas/Table1'
        timings:
          additionalProperties:
            type: number
          type: object
          title: Timings
          description: Seconds per stage.
        warnings:
          items:
            type: string
          type: array
          title: Warnings
          description: Things a user should know about the result.
        objects:
          items:
            $ref: '#/components/schemas/ObjectReport'
          type: array
          title: Objects
          description: 'Per object, for files with several (3MF plates, OBJ groups): each repaired on
            its own; matches, holes and removed above gather them all, verification is of the whole result.'
      type: object
      required:
      - status
      - input
      title: RepairReport
    SelectionReport:
      properties:
        consistent:
          type: boolean
          title: Consistent
          default: true
        method:
          type: string
          enum:
          - dfs
          - union_find
          title: Method
          default: dfs
        artificial_matches:
          type: integer
          title: Artificial Matches
          default: 0
        rejected_inconsistent:
          type: integer
          title: Rejected Inconsistent
          default: 0
        components_flipped:
          items:
            type: integer
          type: array
          title: Components Flipped
        faces_flipped:
          type: integer
          title: Faces Flipped
          default: 0
        flipped:
          items:
            $ref: '#/components/schemas/FlippedComponent'
          type: array
          title: Flipped
          description: Where each flipped component is.
      type: object
      title: SelectionReport
    SolidifyReport:
      properties:
        method:
          type: string
          enum:
          - none
          - thicken
          - wrap
          title: Method
          default: none
        applied:
          type: boolean
          title: Applied
          default: false
        note:
          anyOf:
          - type: string
          - type: 'null'
          title: Note
          description: What was done, or why it was not applied.
        thickness:
          anyOf:
          - type: number
          - type: 'null'
          title: Thickness
          description: 'thicken: total thickness, mm (half on each side of the sheet; the border is rounded
            by a half-thickness radius).'
        wrap_distance:
          anyOf:
          - type: number
          - type: 'null'
          title: Wrap Distance
          description: 'wrap: distance of the closed surface from the input, mm (enclosed cavities filled).'
        source:
          type: string
          enum:
          - user
          - default
          title: Source
          description: 'Where the thickness or distance came from (default: a fraction of the bounding-box
            diagonal).'
          default: user
        offset:
          type: number
          title: Offset
          description: 'Distance of the result''s surface from the input surface by construction, mm:
            thickness / 2 or wrap_distance.'
          default: 0.0
        resolution:
          type: number
          title: Resolution
          description: Level-set lattice spacing (the largest axis), mm.
          default: 0.0
        lattice_points:
          type: integer
          title: Lattice Points
          description: Points the level set sampled.
          default: 0
        band_points:
          type: integer
          title: Band Points
          description: Of those, measured exactly (near the surface).
          default: 0
        output_to_input_max:
          type: number
          title: Output To Input Max
          description: Largest distance from a result vertex to the input surface, mm (ideally the offset).
          default: 0.0
        output_to_input_mean:
          type: number
          title: Output To Input Mean
          default: 0.0
        input_to_output_max:
          type: number
          title: Input To Output Max
          description: 'Largest distance from an input vertex or face centre to the result''s surface,
            mm: how far the surface moved.'
          default: 0.0
        input_to_output_mean:
          type: number
          title: Input To Output Mean
          default: 0.0
        volume:
          type: number
          title: Volume
          description: Volume of the result, mm³.
          default: 0.0
        shells:
          type: integer
          title: Shells
          description: Closed shells in the result.
          default: 0
        seconds:
          type: number
          title: Seconds
          default: 0.0
      type: object
      title: SolidifyReport
      description: 'An open sheet or a soup made into a solid on request (``solidify``): the zero level
        set of

        an offset of the input surface (manifold3d''s level set over an unsigned distance) replaces

        the result. Applied only where the repair refused the input or could not verify it; the

        matches and holes above describe that repair.'
    Table1:
      properties:
        vertices:
          type: integer
          title: Vertices
          default: 0
        edges:
          type: integer
          title: Edges
          default: 0
        facets:
          type: integer
          title: Facets
          default: 0
        borders:
          type: integer
          title: Borders
          default: 0
        border_points:
          type: integer
          title: Border Points
          default: 0
        matches:
          type: integer
          title: Matches
          default: 0
        holes:
          type: integer
          title: Holes
          default: 0
        hole_points:
          type: integer
          title: Hole Points
          default: 0
        stitching_time:
          type: number
          title: Stitching Time
          default: 0.0
        triangulation_time:
          type: number
          title: Triangulation Time
          default: 0.0
        total_time:
          type: number
          title: Total Time
          default: 0.0
      type: object
      title: Table1
      description: The columns of Barequet & Sharir's Table 1.
    TopologyReport:
      properties:
        components:
          type: integer
          title: Components
          default: 0
        nonmanifold_edges:
          type: integer
          title: Nonmanifold Edges
          description: Edges with 3+ faces in the input, split apart.
          default: 0
        nonmanifold_vertices:
          type: integer
          title: Nonmanifold Vertices
          description: Pinch vertices split into one copy per fan.
          default: 0
        faces_flipped_for_consistency:
          type: integer
          title: Faces Flipped For Consistency
          description: Faces reversed to orient each component consistently.
          default: 0
        non_orientable_components:
          type: integer
          title: Non Orientable Components
          default: 0
        borders:
          type: integer
          title: Borders
          default: 0
        border_points:
          type: integer
          title: Border Points
          description: Vertices on border loops (Table 1).
          default: 0
        border_loops_split:
          type: integer
          title: Border Loops Split
          description: Non-simple border cycles broken into simple ones (§4).
          default: 0
        clean_solid:
          type: boolean
          title: Clean Solid
          description: 'The input was already one clean solid: cleanup removed nothing (bit-identical
            vertices welded, no degenerate or duplicate face), every edge has two oppositely wound faces,
            every vertex one fan, one shell facing outward. The border, matching, stitching and hole stages
            had nothing to do; the shell''s volume and area were summed once, for the shells stage and
            verification; intersections and verification ran as on any input (see verification.manifold3d_scope).
            Set by a repair of one object (false in an analysis and for a file of several objects).'
          default: false
      type: object
      title: TopologyReport
    UploadView:
      properties:
        filename:
          anyOf:
          - type: string
          - type: 'null'
          title: Filename
          description: As the client named it (informational only).
        size:
          type: integer
          title: Size
          description: Bytes.
        sha256:
          anyOf:
          - type: string
          - type: 'null'
          title: Sha256
          description: 'SHA-256 of the upload, hex. Computed by a worker, off the submit path: null for
            about a second after the submit while a worker runs, longer when none does, and on a job canceled
            before one saw it. A submit with an Idempotency-Key is hashed on the way in.'
        content_type:
          type: string
          title: Content Type
        format:
          type: string
          title: Format
          description: 'Detected input format: stl, 3mf or obj.'
      type: object
      required:
      - filename
      - size
      - sha256
      - content_type
      - format
      title: UploadView
    VerifyReport:
      properties:
        manifold3d_status:
          type: string
          enum:
          - not_run
          - no_error
          - non_finite_vertex
          - not_manifold
          - vertex_out_of_bounds
          - properties_wrong_length
          - missing_position_properties
          - merge_vectors_different_lengths
          - merge_index_out_of_bounds
          - transform_wrong_length
          - run_index_wrong_length
          - face_id_wrong_length
          - invalid_construction
          - result_too_large
          - invalid_tangents
          - cancelled
          - exception
          title: Manifold3D Status
          description: manifold3d's status, mapped to our vocabulary (not the library's spelling).
          default: not_run
        manifold3d_scope:
          type: string
          enum:
          - ingest
          - manifold_check
          title: Manifold3D Scope
          description: 'What of manifold3d''s ingest gave the status: ''ingest'', the whole conversion
            to a Manifold; ''manifold_check'', its first phase (finite coordinates, indices in range,
            every halfedge paired with one opposite halfedge), after which no finite input is rejected:
            the rest of the ingest (normals, coplanar faces, degenerate edges, sorting) was stopped, on
            a large mesh that needed no repair.'
          default: ingest
        manifold3d_message:
          anyOf:
          - type: string
          - type: 'null'
          title: Manifold3D Message
          description: What manifold3d said, verbatim, when its status was not no_error.
        manifold3d_ok:
          type: boolean
          title: Manifold3D Ok
          default: false
        watertight:
          type: boolean
          title: Watertight
          default: false
        winding_consistent:
          type: boolean
          title: Winding Consistent
          default: false
        outward:
          type: boolean
          title: Outward
          default: false
        volume:
          type: number
          title: Volume
          default: 0.0
        surface_area:
          type: number
          title: Surface Area
          default: 0.0
        genus:
          anyOf:
          - type: integer
          - type: 'null'
          title: Genus
        shells:
          type: integer
          title: Shells
          default: 0
        boundary_edges:
          type: integer
          title: Boundary Edges
          default: 0
        nonmanifold_edges:
          type: integer
          title: Nonmanifold Edges
          default: 0
        float32_roundtrip:
          type: boolean
          title: Float32 Roundtrip
          description: Checked after rounding to float32 as STL stores it.
          default: true
        reasons:
          items:
            type: string
          type: array
          title: Reasons
          description: Why verification failed, when it did.
      type: object
      title: VerifyReport
  securitySchemes:
    BearerKey:
      type: http
      description: '`Authorization: Bearer KEY`, a key of PRINTPREP_API_KEYS'
      scheme: bearer
    ApiKeyHeader:
      type: apiKey
      description: '`X-API-Key: KEY`, a key of PRINTPREP_API_KEYS'
      in: header
      name: X-API-Key
